// RunRecord <-> JSON: what `boldcast bids ... participant` leaves per run, read back by
// the reports, `group` and resuming.
#include "boldcast/error.h"
#include "boldcast/report.h"

namespace boldcast {

namespace {

const Json& member(const Json& j, const std::string& key, const std::string& source) {
    const Json* v = j.find(key);
    if (!v) throw FormatError(source, key, "", "missing from the run record");
    return *v;
}

std::string stringMember(const Json& j, const std::string& key, const std::string& source) {
    const Json& v = member(j, key, source);
    if (!v.isString()) throw FormatError(source, key, v.dump(), "expected a string");
    return v.asString();
}

}  // namespace

Json RunRecord::toJson() const {
    Json j = Json::object();
    j.set("id", id);
    Json e = Json::object();
    for (const auto& [k, v] : entities) e.set(k, v);
    j.set("entities", e);
    j.set("bold", bold);
    j.set("inputs", inputs);
    Json out = Json::object();
    out.set("bcv", bcv);
    out.set("vdb", vdb);
    out.set("activity_nifti", activityNifti);
    out.set("sidecar", sidecar);
    j.set("outputs", out);
    j.set("ok", ok);
    j.set("error", error);
    j.set("prep", prepSummary);
    j.set("options", options);
    j.set("warnings", Json::arrayOf(warnings));
    j.set("inputs_hash", inputsHash);
    return j;
}

RunRecord RunRecord::fromJson(const Json& j, const std::string& source) {
    if (!j.isObject()) throw FormatError(source, "", "", "a run record must be a JSON object");
    RunRecord r;
    r.id = stringMember(j, "id", source);
    const Json& e = member(j, "entities", source);
    if (!e.isObject()) throw FormatError(source, "entities", e.dump(), "expected an object");
    for (const auto& [k, v] : e.members()) {
        if (!v.isString()) throw FormatError(source, "entities." + k, v.dump(), "expected a string");
        r.entities[k] = v.asString();
    }
    r.bold = stringMember(j, "bold", source);
    r.inputs = member(j, "inputs", source);
    const Json& out = member(j, "outputs", source);
    r.bcv = stringMember(out, "bcv", source);
    r.vdb = stringMember(out, "vdb", source);
    r.activityNifti = stringMember(out, "activity_nifti", source);
    r.sidecar = stringMember(out, "sidecar", source);
    const Json& ok = member(j, "ok", source);
    if (!ok.isBool()) throw FormatError(source, "ok", ok.dump(), "expected true or false");
    r.ok = ok.asBool();
    r.error = stringMember(j, "error", source);
    r.prepSummary = member(j, "prep", source);
    r.options = member(j, "options", source);
    const Json& w = member(j, "warnings", source);
    if (!w.isArray()) throw FormatError(source, "warnings", w.dump(), "expected an array of strings");
    for (const Json& s : w.items()) {
        if (!s.isString()) throw FormatError(source, "warnings", s.dump(), "expected a string");
        r.warnings.push_back(s.asString());
    }
    r.inputsHash = stringMember(j, "inputs_hash", source);
    return r;
}

}  // namespace boldcast
