// `boldcast bids`: the runs of a BIDS dataset selected, resolved to prep's inputs, run (or
// skipped when up to date), and written as a BIDS-Derivatives dataset (docs/bids-app.md).
#include <sys/stat.h>
#include <sys/wait.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <ostream>
#include <set>
#include <sstream>
#include <thread>

#include "boldcast/atomic_file.h"
#include "boldcast/cohort.h"
#include "boldcast/text.h"
#include "boldcast/version.h"

namespace fs = std::filesystem;

namespace boldcast {

// The memory model, term by term from how prep holds a run: a fixed part (the libraries and
// the per-voxel maps of a small run: 172 MiB, prep's peak over a seed-size functional alone
// less that functional and its results), the functional run once as stored, its per-volume
// float results in memory up to 512 MiB (beyond, in a scratch file that the page cache holds,
// not the process), the structural as float32, the activity NIfTI's gzip buffer (up to 64 MiB,
// grown by doubling; the app always writes that file) and, for the .vdb, its grids held until
// written (the structural's, dense, and the active voxels'). Fitted to `boldcast prep --json`'s
// peak_rss_bytes on the seed-size run here and the HCP-scale figure of docs/PERFORMANCE-full.md
// (2479 MiB, .bcv only); docs/bids-app.md has the measurements. The 1.2 margin keeps the
// prediction above each measured peak (by 20-30 %).
uint64_t predictPrepPeakBytes(const NiftiHeader& func, const NiftiHeader* structural, bool vdb) {
    const double mib = 1024.0 * 1024.0;
    const double voxelVolumes = static_cast<double>(func.voxelsPerVolume()) * static_cast<double>(func.timepoints());
    const double results = std::min(4.0 * voxelVolumes, 512.0 * mib);
    const double structBytes = structural ? 4.0 * static_cast<double>(structural->voxelsPerVolume()) : 0.0;
    const double niftiBuffer = 1.25 * std::min(4.0 * voxelVolumes, 64.0 * mib);
    const double vdbGrids = vdb ? 2.5 * structBytes + 0.25 * results : 0.0;
    const double peak = 172.0 * mib + static_cast<double>(func.dataBytes()) + results + structBytes + niftiBuffer + vdbGrids;
    return static_cast<uint64_t>(1.2 * peak);
}

// Below ~10^8 voxel-volumes prep's run is dominated by reading and writing, which do not
// scale with threads (measured in docs/bids-app.md): one thread a job, and more jobs at once.
int prepThreadsFor(uint64_t voxelVolumes, int cores) {
    if (cores < 1) cores = 1;
    if (voxelVolumes < 100000000ull) return 1;
    return cores;
}

std::string hashText(const std::string& text) {
    uint64_t h = 1469598103934665603ull;
    for (unsigned char c : text) {
        h ^= c;
        h *= 1099511628211ull;
    }
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
    return buf;
}

namespace {

std::string joined(const std::vector<std::string>& items, const std::string& sep = ", ") {
    std::string s;
    for (const std::string& i : items) s += (s.empty() ? "" : sep) + i;
    return s;
}

// A number as a person writes it: 0.72, 3.1 (not toString's 17 digits, 0.71999999999999997).
std::string num(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.15g", v);
    return buf;
}

std::string absolute(const std::string& p) { return fs::weakly_canonical(fs::absolute(p)).string(); }

// file:// URI of an absolute path, percent-encoding what a URI path may not hold.
std::string fileUri(const std::string& path) {
    std::string s = "file://";
    for (unsigned char c : absolute(path)) {
        if (std::isalnum(c) || c == '/' || c == '-' || c == '_' || c == '.' || c == '~') {
            s += static_cast<char>(c);
        } else {
            char buf[4];
            std::snprintf(buf, sizeof buf, "%%%02X", c);
            s += buf;
        }
    }
    return s;
}

std::string shellQuote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

std::string withoutPrefix(const std::string& v, const std::string& prefix) {
    return v.rfind(prefix, 0) == 0 ? v.substr(prefix.size()) : v;
}

// BIDS indices compare as numbers: --run 1 selects run-01.
bool sameIndex(const std::string& a, const std::string& b) {
    const auto strip = [](const std::string& s) {
        const size_t i = s.find_first_not_of('0');
        return i == std::string::npos ? std::string("0") : s.substr(i);
    };
    const bool numeric = !a.empty() && !b.empty() && std::all_of(a.begin(), a.end(), ::isdigit) && std::all_of(b.begin(), b.end(), ::isdigit);
    return numeric ? strip(a) == strip(b) : a == b;
}

bool matchesAny(const std::vector<std::string>& wanted, const std::string& value, bool index = false) {
    if (wanted.empty()) return true;
    return std::any_of(wanted.begin(), wanted.end(), [&](const std::string& w) { return index ? sameIndex(w, value) : w == value; });
}

// "path: size mtime" of every input, for the resume key.
std::string statLine(const std::string& path) {
    struct stat st {};
    if (path.empty()) return "-";
    if (::stat(path.c_str(), &st) != 0) return path + ": missing";
    return path + ": " + std::to_string(st.st_size) + " " + std::to_string(st.st_mtim.tv_sec) + "." + std::to_string(st.st_mtim.tv_nsec);
}

Json pathOrNull(const std::string& p) { return p.empty() ? Json() : Json(p); }

// A saved run record; throws naming the file when it is not one.
RunRecord readRecord(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open");
    std::stringstream s;
    s << in.rdbuf();
    return RunRecord::fromJson(Json::parse(s.str(), path), path);
}

// One selected run, resolved to prep's inputs (or to why it cannot run).
struct Job {
    BidsRun run;
    std::string id;
    BidsName outName;       // the output's entities: the source's, plus space (and res) with derivatives
    std::string relFolder;  // sub-XX/[ses-YY/]func
    std::string func, t1w, events, mask, confounds;  // prep's inputs
    std::vector<std::string> sidecars;               // merged in this order
    double tr = 0.0;
    std::string taskName;
    Json sliceTiming;
    bool sliceTimingCorrected = false;  // by fMRIPrep, before prep
    std::vector<std::string> warnings;
    std::string error;  // non-empty: fails without running
    int64_t voxels = 0, volumes = 0;
    uint64_t memBytes = 0;
    int threads = 1;

    std::string out(const std::string& ext) const { return relFolder + "/" + outName.stem() + "_desc-activity_bold" + ext; }
    // Realignment's estimates, fMRIPrep's name and columns (written when prep realigns).
    std::string motionTable() const { return relFolder + "/" + outName.stem() + "_desc-confounds_timeseries.tsv"; }
    std::string record() const { return "logs/" + id + ".json"; }
};

// Realignment gives raw runs a framewise displacement of their own; the rest needs fMRIPrep's tables.
bool usesConfounds(const PrepOptions& p) {
    return !p.confoundStrategy.empty() || !p.confoundColumns.empty() || (p.fdCensor > 0 && !p.realign);
}

// The RepetitionTime, TaskName and SliceTiming of the merged sidecars, checked against the
// headers: the TR against prep's input `h`, the slices against the acquisition's `raw` (fMRIPrep
// resamples the bold to its space, so the slice count is the raw run's).
void readRunMetadata(Job& job, const Json& merged, const NiftiHeader& h, const NiftiHeader& raw) {
    const std::string where = job.sidecars.empty() ? std::string("no sidecar applies to it")
                                                   : "merged from " + joined(job.sidecars);
    const Json* tr = merged.find("RepetitionTime");
    if (!tr) throw FormatError(job.run.path, "RepetitionTime", "", "missing from the sidecars (" + where + ")");
    if (!tr->isNumber() || !(tr->asNumber() > 0) || !std::isfinite(tr->asNumber()))
        throw FormatError(job.run.path, "RepetitionTime", tr->dump(), "must be a positive number of seconds (" + where + ")");
    job.tr = tr->asNumber();
    const double headerTr = h.trSeconds();
    if (headerTr > 0 && std::fabs(headerTr - job.tr) > 1e-3 * job.tr)
        job.warnings.push_back("RepetitionTime " + num(job.tr) + " s in the sidecars, pixdim[4] " + num(headerTr) +
                               " s in " + job.func + ": using the sidecars'");
    if (const Json* t = merged.find("TaskName")) {
        if (!t->isString()) throw FormatError(job.run.path, "TaskName", t->dump(), "must be a string (" + where + ")");
        job.taskName = t->asString();
    } else {
        job.warnings.push_back("no TaskName in the sidecars of " + job.run.path);
    }
    if (const Json* st = merged.find("SliceTiming")) {
        if (!st->isArray()) throw FormatError(job.run.path, "SliceTiming", st->dump(), "must be an array of seconds (" + where + ")");
        int axis = 2;
        if (const Json* dir = merged.find("SliceEncodingDirection")) {
            const std::string d = dir->isString() ? dir->asString() : dir->dump();
            const std::string a = d.size() == 2 && d[1] == '-' ? d.substr(0, 1) : d;
            if (a == "i") axis = 0;
            else if (a == "j") axis = 1;
            else if (a == "k") axis = 2;
            else throw FormatError(job.run.path, "SliceEncodingDirection", d, "expected i, j, k, i-, j- or k-");
        }
        const int64_t slices = raw.dims[axis];
        if (static_cast<int64_t>(st->size()) != slices)
            throw FormatError(job.run.path, "SliceTiming", toString(st->size()) + " entries",
                              "expected one per slice (" + toString(slices) + ", dim[" + toString(axis + 1) + "] of the header)");
        for (size_t i = 0; i < st->size(); ++i) {
            const Json& v = (*st)[i];
            if (!v.isNumber() || !(v.asNumber() >= 0) || !(v.asNumber() < job.tr))
                throw FormatError(job.run.path, "SliceTiming[" + toString(i) + "]", v.dump(),
                                  "must be within [0, RepetitionTime = " + num(job.tr) + " s)");
        }
        job.sliceTiming = *st;
        // fMRIPrep says in its sidecar whether it corrected slice timing.
        const Json* corrected = merged.find("SliceTimingCorrected");
        job.sliceTimingCorrected = corrected && corrected->isBool() && corrected->asBool();
    }
}

struct App {
    const BidsAppOptions& o;
    std::ostream& out;
    std::ostream& err;
    std::string outputDir;
    int cores = 1;

    App(const BidsAppOptions& options, std::ostream& o_, std::ostream& e_) : o(options), out(o_), err(e_) {}

    void checkArguments() const {
        if (o.level != "participant" && o.level != "group")
            throw BidsAppError("analysis level = " + o.level + ": expected participant or group");
        std::error_code ec;
        if (!fs::is_directory(o.bidsDir, ec)) throw BidsAppError(o.bidsDir + ": BIDS_DIR is not a folder");
        if (!fs::is_regular_file(fs::path(o.bidsDir) / "dataset_description.json", ec))
            throw BidsAppError(o.bidsDir + ": no dataset_description.json: not a BIDS dataset");
        const fs::path bids = absolute(o.bidsDir), output = absolute(o.outputDir);
        if (output == bids) throw BidsAppError(o.outputDir + ": OUTPUT_DIR is BIDS_DIR itself; give a folder of its own (as BIDS_DIR/derivatives/boldcast)");
        const fs::path rel = output.lexically_relative(bids);
        if (!rel.empty() && rel.begin()->string() != ".." && rel.begin()->string().rfind("sub-", 0) == 0)
            throw BidsAppError(o.outputDir + ": OUTPUT_DIR is inside " + (bids / *rel.begin()).string() +
                               ", a participant's folder of the dataset");
        if (!o.derivatives.empty() && !fs::is_directory(o.derivatives, ec)) throw BidsAppError(o.derivatives + ": --derivatives is not a folder");
        if (usesConfounds(o.prep) && o.derivatives.empty())
            throw BidsAppError("--confound-strategy, --confound-columns and --fd-censor with --no-realign need --derivatives (fMRIPrep's confounds tables)");
        if (!o.derivatives.empty()) {
            const size_t colon = o.space.find(':');
            const std::string name = o.space.substr(0, colon), res = colon == std::string::npos ? "" : o.space.substr(colon + 1);
            const auto label = [](const std::string& v) {
                return !v.empty() && std::all_of(v.begin(), v.end(), [](char ch) { return std::isalnum(static_cast<unsigned char>(ch)) != 0; });
            };
            if (!label(name) || (colon != std::string::npos && (res.rfind("res-", 0) != 0 || !label(res.substr(4)))))
                throw BidsAppError("--space = " + o.space + ": expected SPACE or SPACE:res-LABEL (letters and digits)");
        }
        if (o.plan && o.level != "participant") throw BidsAppError("--plan lists the participant level's jobs: give participant");
        // The options alone, as prep checks them; what depends on a run's files (events for
        // --mode events, a confounds table) is checked per run.
        PrepOptions probe = o.prep;
        probe.func = "func.nii.gz";
        probe.output = "out.bcv";
        probe.events = "events.tsv";
        if (usesConfounds(o.prep)) probe.confounds = "confounds.tsv";
        try {
            validatePrepOptions(probe);
        } catch (const Error& e) {
            throw BidsAppError(e.what());
        }
    }

    // bids-validator from $BOLDCAST_BIDS_VALIDATOR or PATH; its errors stop everything.
    void validate() const {
        std::string exe;
        if (const char* env = std::getenv("BOLDCAST_BIDS_VALIDATOR"); env && *env) {
            exe = env;
            if (::access(exe.c_str(), X_OK) != 0) throw BidsAppError("$BOLDCAST_BIDS_VALIDATOR = " + exe + ": not an executable file");
        } else if (const char* path = std::getenv("PATH")) {
            std::stringstream dirs(path);
            for (std::string d; std::getline(dirs, d, ':');) {
                const std::string c = (d.empty() ? std::string(".") : d) + "/bids-validator";
                if (::access(c.c_str(), X_OK) == 0) {
                    exe = c;
                    break;
                }
            }
        }
        if (exe.empty()) {
            err << "boldcast bids: warning: bids-validator is not on PATH (nor $BOLDCAST_BIDS_VALIDATOR): the dataset was not validated\n";
            return;
        }
        FILE* p = ::popen((shellQuote(exe) + " " + shellQuote(o.bidsDir) + " 2>&1").c_str(), "r");
        if (!p) throw BidsAppError(exe + ": cannot start the validator");
        std::string report;
        char buf[4096];
        for (size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) report.append(buf, n);
        const int status = ::pclose(p);
        const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
        if (code != 0) {
            err << report;
            throw BidsAppError(exe + " found errors in " + o.bidsDir + " (exit " + toString(code) +
                               "; its report is above); --skip-bids-validation runs anyway");
        }
    }

    std::vector<BidsRun> select(const BidsLayout& layout, std::vector<std::string>& filterWarnings) const {
        std::vector<std::string> subs, sess;
        for (const std::string& s : o.participants) subs.push_back(withoutPrefix(s, "sub-"));
        for (const std::string& s : o.sessions) sess.push_back(withoutPrefix(s, "ses-"));
        const std::vector<BidsRun> all = layout.boldRuns();
        std::vector<BidsRun> chosen;
        for (const BidsRun& r : all) {
            if (!matchesAny(subs, r.subject) || !matchesAny(sess, r.session)) continue;
            const bool named = r.nameError.empty();
            // A run whose name did not parse has no task or run to filter on.
            if (!o.tasks.empty() && !(named && matchesAny(o.tasks, r.name.get("task")))) continue;
            if (!o.runs.empty() && !(named && matchesAny(o.runs, r.name.get("run"), true))) continue;
            chosen.push_back(r);
        }
        auto unmatched = [&](const char* flag, const std::vector<std::string>& values, auto get, bool index) {
            for (const std::string& v : values)
                if (std::none_of(chosen.begin(), chosen.end(), [&](const BidsRun& r) { return index ? sameIndex(v, get(r)) : v == get(r); }))
                    filterWarnings.push_back(std::string(flag) + " " + v + " matched no run");
        };
        std::string filters;
        auto describe = [&](const char* flag, const std::vector<std::string>& v) {
            if (!v.empty()) filters += std::string(filters.empty() ? "" : " ") + flag + " " + joined(v, " ");
        };
        describe("--participant-label", o.participants);
        describe("--task", o.tasks);
        describe("--session", o.sessions);
        describe("--run", o.runs);
        if (chosen.empty())
            throw BidsAppError(all.empty() ? o.bidsDir + ": no functional runs (sub-*/[ses-*/]func/*_bold.nii[.gz])"
                                           : "no run matched the filters (" + filters + ") among the " + toString(all.size()) +
                                                 " functional runs of " + o.bidsDir);
        unmatched("--participant-label", subs, [](const BidsRun& r) { return r.subject; }, false);
        unmatched("--task", o.tasks, [](const BidsRun& r) { return r.name.get("task"); }, false);
        unmatched("--session", sess, [](const BidsRun& r) { return r.session; }, false);
        unmatched("--run", o.runs, [](const BidsRun& r) { return r.name.get("run"); }, true);
        return chosen;
    }

    Job resolve(const BidsRun& run, const BidsLayout& layout, const FmriprepLayout* fmriprep) const {
        Job job;
        job.run = run;
        job.relFolder = "sub-" + run.subject + (run.session.empty() ? "" : "/ses-" + run.session) + "/func";
        if (!run.nameError.empty()) {
            // No entities to name it by: the file's own name without _bold.nii[.gz].
            std::string base = fs::path(run.path).filename().string();
            base = base.substr(0, base.rfind("_bold"));
            job.id = base;
            job.outName.entities = {{"sub", run.subject}};
            if (!run.session.empty()) job.outName.entities.emplace_back("ses", run.session);
            job.error = run.nameError;
            return job;
        }
        job.outName = run.name;
        job.outName.suffix.clear();
        job.outName.extension.clear();
        job.id = job.outName.stem();
        try {
            const BidsMetadata raw = layout.metadata(run.path, run.name);
            Json merged = raw.merged;
            job.sidecars = raw.sources;
            job.warnings = raw.warnings;
            job.func = run.path;
            NiftiHeader t1wHeader;
            if (fmriprep) {
                // The output's name (and the record's) carries the space, also when the run
                // fails for want of it: once the space is there, its record replaces the failed one.
                const size_t colon = o.space.find(':');
                job.outName = job.outName.with("space", o.space.substr(0, colon));
                if (colon != std::string::npos) job.outName = job.outName.with("res", withoutPrefix(o.space.substr(colon + 1), "res-"));
                job.id = job.outName.stem();
                const FmriprepRun d = fmriprep->find(run, o.space);
                const BidsName dn = parseBidsName(fs::path(d.bold).filename().string());
                job.outName = job.outName.with("space", dn.get("space")).with("res", dn.get("res"));
                job.id = job.outName.stem();
                job.func = d.bold;
                job.mask = d.mask;
                job.t1w = d.t1w;
                for (const auto& [k, v] : d.metadata.merged.members()) merged.set(k, v);
                job.sidecars.insert(job.sidecars.end(), d.metadata.sources.begin(), d.metadata.sources.end());
                job.warnings.insert(job.warnings.end(), d.metadata.warnings.begin(), d.metadata.warnings.end());
                job.warnings.insert(job.warnings.end(), d.warnings.begin(), d.warnings.end());
                if (usesConfounds(o.prep)) {
                    if (d.confounds.empty())
                        throw FormatError(d.bold, "confounds", "", "no desc-confounds_timeseries.tsv beside it, and the confound options need one");
                    job.confounds = d.confounds;
                } else if (!d.confounds.empty()) {
                    job.warnings.push_back("confounds available and unused: " + d.confounds +
                                           " (--confound-strategy or --confound-columns regresses them out)");
                }
            } else {
                const BidsName subject = BidsName{{{"sub", run.subject}}, "", ""};
                const BidsStructural s = layout.structural(run, "T1w", subject);
                job.t1w = s.path;
                job.warnings.insert(job.warnings.end(), s.warnings.begin(), s.warnings.end());
            }
            job.events = layout.events(run.path, run.name);
            const NiftiHeader h = readNiftiHeader(job.func);
            readRunMetadata(job, merged, h, job.func == run.path ? h : readNiftiHeader(run.path));
            job.voxels = static_cast<int64_t>(h.voxelsPerVolume());
            job.volumes = h.timepoints();
            t1wHeader = readNiftiHeader(job.t1w);
            job.memBytes = predictPrepPeakBytes(h, &t1wHeader, !o.noVdb);
            job.threads = prepThreadsFor(static_cast<uint64_t>(job.voxels) * static_cast<uint64_t>(job.volumes), cores);
        } catch (const Error& e) {
            job.error = e.what();
        }
        return job;
    }

    // Every option that shapes a run's outputs (not --threads, --no-reports: the result is the same).
    Json optionsOf(const Job& job) const {
        const PrepOptions& p = o.prep;
        Json j = Json::object();
        j.set("mode", p.mode.empty() ? Json(job.events.empty() ? "design-free" : "events") : Json(p.mode));
        j.set("skip_volumes", p.skipVolumes);
        j.set("tr_seconds", job.tr);
        j.set("highpass_seconds", p.highpass > 0 ? Json(p.highpass) : Json());
        j.set("polort", p.polort >= 0 ? Json(p.polort) : Json());
        j.set("fwhm_mm", p.fwhm);
        j.set("tsigma_volumes", p.tsigma);
        j.set("baseline", p.baseline);
        j.set("units", p.units);
        j.set("min_cluster", static_cast<long long>(p.minCluster));
        j.set("floor_threshold", p.floorThreshold >= 0 ? Json(p.floorThreshold) : Json());
        j.set("t_threshold", p.tThreshold);
        j.set("power_z", p.powerZ);
        j.set("confound_strategy", p.confoundStrategy.empty() ? Json() : Json(p.confoundStrategy));
        j.set("confound_columns", Json::arrayOf(p.confoundColumns));
        j.set("fd_censor_mm", p.fdCensor > 0 ? Json(p.fdCensor) : Json());
        j.set("realign", p.realign);
        j.set("realign_ref", p.realign ? Json(p.realignRef) : Json());
        j.set("realign_interp", p.realign ? Json(p.realignInterp) : Json());
        j.set("motion_regressors", p.motionRegressors.empty() ? Json() : Json(p.motionRegressors));
        j.set("coregister", p.coregister);
        j.set("brick_size", p.brickSize);
        j.set("codec", p.codec);
        j.set("vdb", !o.noVdb);
        j.set("space", o.derivatives.empty() ? Json() : Json(o.space));
        return j;
    }

    Json inputsOf(const Job& job) const {
        Json j = Json::object();
        j.set("bold", pathOrNull(job.func));
        j.set("t1w", pathOrNull(job.t1w));
        j.set("events", pathOrNull(job.events));
        j.set("mask", pathOrNull(job.mask));
        j.set("confounds", pathOrNull(job.confounds));
        j.set("sidecars", Json::arrayOf(job.sidecars));
        if (job.func != job.run.path) j.set("raw_bold", job.run.path);
        return j;
    }

    std::string inputsHashOf(const Job& job) const {
        std::string key = std::string("boldcast ") + kVersion + "\n";
        for (const std::string& p : {job.run.path, job.func, job.t1w, job.events, job.mask, job.confounds}) key += statLine(p) + "\n";
        for (const std::string& p : job.sidecars) key += statLine(p) + "\n";
        key += optionsOf(job).dump() + "\n" + job.error + "\n";
        return hashText(key);
    }

    // The run as one `boldcast prep` command (recorded in the .bcv's provenance and the sidecar).
    static std::vector<std::string> prepCommandLine(const PrepOptions& p) {
        std::vector<std::string> c = {"boldcast", "prep", "--func", p.func, "--struct", p.structural};
        auto add = [&](const std::string& flag, const std::string& v) {
            if (!v.empty()) {
                c.push_back(flag);
                c.push_back(v);
            }
        };
        add("--events", p.events);
        add("--mask", p.mask);
        add("--confounds", p.confounds);
        add("--confound-strategy", p.confoundStrategy);
        add("--confound-columns", joined(p.confoundColumns, ","));
        if (p.fdCensor > 0) add("--fd-censor", num(p.fdCensor));
        add("--mode", p.mode);
        add("--tr", num(p.tr));
        if (p.skipVolumes > 0) add("--skip-volumes", toString(p.skipVolumes));
        if (p.highpass > 0) add("--highpass", num(p.highpass));
        if (p.polort >= 0) add("--polort", toString(p.polort));
        add("--fwhm", num(p.fwhm));
        add("--tsigma", num(p.tsigma));
        add("--baseline", p.baseline);
        add("--units", p.units);
        add("--min-cluster", toString(p.minCluster));
        if (p.floorThreshold >= 0) add("--floor", num(p.floorThreshold));
        add("--t-threshold", num(p.tThreshold));
        add("--power-z", num(p.powerZ));
        if (!p.realign) c.push_back("--no-realign");
        else {
            add("--realign-ref", p.realignRef);
            add("--realign-interp", p.realignInterp);
            add("--motion-regressors", p.motionRegressors);
            add("--motion-out", p.motionOut);
        }
        if (!p.coregister) c.push_back("--trust-headers");
        add("--brick-size", toString(p.brickSize));
        add("--codec", p.codec);
        add("-o", p.output);
        add("--vdb", p.vdb);
        add("--activity-nifti", p.activityNifti);
        return c;
    }

    // BIDS URI of an input: bids:raw:PATH or bids:fmriprep:PATH (DatasetLinks in dataset_description.json).
    std::string sourceUri(const std::string& path) const {
        const std::string a = absolute(path);
        for (const auto& [name, root] : {std::pair<std::string, std::string>{"fmriprep", o.derivatives}, {"raw", o.bidsDir}}) {
            if (root.empty()) continue;
            const fs::path rel = fs::path(a).lexically_relative(absolute(root));
            if (!rel.empty() && rel.begin()->string() != "..") return "bids:" + name + ":" + rel.string();
        }
        return fileUri(path);
    }

    Json sidecarOf(const Job& job, const Json& summary) const {
        const bool glm = summary["mode"].asString() == "events";
        Json s = Json::object();
        s.set("Description", std::string("Activity over time by boldcast prep (") + (glm ? "events mode: the fitted task signal" : "design-free mode") +
                                 "), in " + o.prep.units + " units; 0 where not significant");
        Json sources = Json::array();
        for (const std::string& p : {job.func, job.t1w, job.events, job.mask, job.confounds})
            if (!p.empty()) sources.push(sourceUri(p));
        s.set("Sources", sources);
        if (!job.taskName.empty()) s.set("TaskName", job.taskName);
        s.set("RepetitionTime", job.tr);
        s.set("Units", o.prep.units);
        s.set("Mode", summary["mode"]);
        s.set("Threshold", summary["default_threshold"]);
        s.set("FloorThreshold", summary["floor_threshold"]);
        const PrepOptions& p = o.prep;
        const std::string cluster = " in 26-connected clusters of at least " + toString(p.minCluster) + " voxels";
        s.set("ThresholdRule",
              glm ? "the fitted task signal in voxels with |t| > " + num(p.tThreshold) + cluster +
                        "; Threshold is 1 median noise sigma in the units (z: 1), the default display threshold"
                  : "voxels whose mean squared activity has a robust z > " + num(p.powerZ) + " over the brain's" + cluster +
                        "; Threshold is 1 median noise sigma in the units (z: 1), the default display threshold, FloorThreshold the "
                        "per-step cleanup level");
        if (!job.sliceTiming.isNull()) {
            s.set("SliceTiming", job.sliceTiming);
            s.set("SliceTimingCorrected", job.sliceTimingCorrected);
            s.set("SliceTimingNote", job.sliceTimingCorrected
                                         ? "slice timing was corrected before boldcast prep (by the derivatives' pipeline)"
                                         : "boldcast prep does not correct slice timing; the source's SliceTiming is kept for reference");
        }
        s.set("PrepOptions", optionsOf(job));
        return s;
    }

    void writeDescription() const {
        Json d = Json::object();
        d.set("Name", "boldcast");
        d.set("BIDSVersion", "1.9.0");
        d.set("DatasetType", "derivative");
        Json gen = Json::object();
        gen.set("Name", "boldcast");
        gen.set("Version", kVersion);
        gen.set("Description", o.commandLine);
        Json genArr = Json::array();
        genArr.push(gen);
        d.set("GeneratedBy", genArr);
        Json sources = Json::array(), links = Json::object();
        Json raw = Json::object();
        raw.set("URL", fileUri(o.bidsDir));
        sources.push(raw);
        links.set("raw", fileUri(o.bidsDir));
        if (!o.derivatives.empty()) {
            Json f = Json::object();
            f.set("URL", fileUri(o.derivatives));
            sources.push(f);
            links.set("fmriprep", fileUri(o.derivatives));
        }
        d.set("SourceDatasets", sources);
        d.set("DatasetLinks", links);
        AtomicFile::writeWhole((fs::path(outputDir) / "dataset_description.json").string(), d.dump(2) + "\n");
        // What the validator of a derivatives dataset would not know: our own formats and the records.
        AtomicFile::writeWhole((fs::path(outputDir) / ".bidsignore").string(), "*.bcv\n*.vdb\nlogs/\n*.html\ngroup.tsv\n");
    }

    void removeOutputs(const Job& job) const {
        std::error_code ec;
        for (const char* ext : {".bcv", ".vdb", ".nii.gz", ".json"}) fs::remove(fs::path(outputDir) / job.out(ext), ec);
        fs::remove(fs::path(outputDir) / job.motionTable(), ec);
    }

    // The run's saved record when it is up to date: ok, made from these inputs and options
    // (the hash), and every output it names still there.
    std::optional<RunRecord> upToDate(const Job& job, const std::string& hash) const {
        const fs::path rec = fs::path(outputDir) / job.record();
        std::error_code ec;
        if (!job.error.empty() || !fs::is_regular_file(rec, ec)) return std::nullopt;
        try {
            RunRecord r = readRecord(rec.string());
            if (!r.ok || r.inputsHash != hash) return std::nullopt;
            for (const std::string& p : {r.bcv, r.vdb, r.activityNifti, r.sidecar})
                if (!p.empty() && !fs::is_regular_file(fs::path(outputDir) / p, ec)) return std::nullopt;
            return r;
        } catch (const Error&) {
            return std::nullopt;  // a broken record is redone
        }
    }

    RunRecord recordOf(const Job& job) const {
        RunRecord r;
        r.id = job.id;
        for (const auto& [k, v] : job.outName.entities) r.entities[k] = v;
        r.bold = job.run.path;
        r.inputs = inputsOf(job);
        r.options = optionsOf(job);
        r.warnings = job.warnings;
        r.inputsHash = inputsHashOf(job);
        return r;
    }

    void saveRecord(const RunRecord& r) const {
        AtomicFile::writeWhole((fs::path(outputDir) / "logs" / (r.id + ".json")).string(), r.toJson().dump(2) + "\n");
    }

    // Errors name the file at fault; one that names none of the run's files (an option that
    // does not fit this run, as --mode events without an events table) is put on its bold.
    static std::string namingAFile(const Job& job, const std::string& message) {
        std::vector<std::string> files = {job.run.path, job.func, job.t1w, job.events, job.mask, job.confounds};
        files.insert(files.end(), job.sidecars.begin(), job.sidecars.end());
        for (const std::string& f : files)
            if (!f.empty() && message.find(f) != std::string::npos) return message;
        return job.run.path + ": " + message;
    }

    // Runs one job; returns its record (saved).
    RunRecord runJob(const Job& job, bool& skipped) const {
        RunRecord r = recordOf(job);
        skipped = false;
        if (std::optional<RunRecord> done = upToDate(job, r.inputsHash)) {
            out << job.id << ": up to date\n";
            skipped = true;
            return *done;
        }
        if (!job.error.empty()) {
            r.error = namingAFile(job, job.error);
            removeOutputs(job);
            saveRecord(r);
            out << job.id << ": failed\n";
            return r;
        }
        const auto t0 = std::chrono::steady_clock::now();
        try {
            fs::create_directories(fs::path(outputDir) / job.relFolder);
            PrepOptions p = o.prep;
            p.func = job.func;
            p.structural = job.t1w;
            p.events = job.events;
            p.mask = job.mask;
            p.confounds = job.confounds;
            p.tr = job.tr;
            p.output = (fs::path(outputDir) / job.out(".bcv")).string();
            p.vdb = o.noVdb ? "" : (fs::path(outputDir) / job.out(".vdb")).string();
            p.activityNifti = (fs::path(outputDir) / job.out(".nii.gz")).string();
            p.motionOut = p.realign ? (fs::path(outputDir) / job.motionTable()).string() : "";
            p.quiet = true;
            p.progress = false;
            p.commandLine = prepCommandLine(p);
            const Json summary = runPrep(p);
            Json side = sidecarOf(job, summary);
            side.set("PrepCommandLine", Json::arrayOf(p.commandLine));
            AtomicFile::writeWhole((fs::path(outputDir) / job.out(".json")).string(), side.dump(2) + "\n");
            r.ok = true;
            r.prepSummary = summary;
            r.bcv = job.out(".bcv");
            r.vdb = o.noVdb ? "" : job.out(".vdb");
            r.activityNifti = job.out(".nii.gz");
            r.sidecar = job.out(".json");
            if (const Json* w = summary.find("warnings"))
                for (const Json& s : w->items()) r.warnings.push_back(s.isString() ? s.asString() : s.dump());
        } catch (const std::exception& e) {
            r.ok = false;
            r.error = namingAFile(job, e.what());
            removeOutputs(job);
        }
        saveRecord(r);
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        out << job.id << ": " << (r.ok ? "done in " + num(std::round(s * 10) / 10) + " s" : std::string("failed")) << "\n";
        return r;
    }

    // Every record in OUTPUT/logs, broken ones named and skipped; with their files' times.
    std::vector<std::pair<RunRecord, fs::file_time_type>> readRecords() const {
        std::vector<std::pair<RunRecord, fs::file_time_type>> records;
        const fs::path logs = fs::path(outputDir) / "logs";
        std::error_code ec;
        if (!fs::is_directory(logs, ec)) return records;
        std::vector<fs::path> files;
        for (const auto& e : fs::directory_iterator(logs))
            if (e.is_regular_file(ec) && e.path().extension() == ".json") files.push_back(e.path());
        std::sort(files.begin(), files.end());
        for (const fs::path& f : files) {
            try {
                records.emplace_back(readRecord(f.string()), fs::last_write_time(f));
            } catch (const Error& e) {
                err << "boldcast bids: warning: skipping a broken run record: " << e.what() << "\n";
            }
        }
        return records;
    }

    std::vector<RunRecord> recordsOf(const std::vector<std::pair<RunRecord, fs::file_time_type>>& all, const std::string& sub) const {
        std::vector<RunRecord> r;
        for (const auto& [rec, t] : all)
            if (rec.entities.count("sub") && rec.entities.at("sub") == sub) r.push_back(rec);
        return r;
    }

    int reportFailures(const std::vector<RunRecord>& records) const {
        int failed = 0;
        for (const RunRecord& r : records)
            if (!r.ok) {
                err << "boldcast bids: failed: " << r.id << ": " << r.error << "\n";
                ++failed;
            }
        return failed;
    }

    Json planOf(const std::vector<Job>& jobs, const std::vector<std::string>& warnings) const {
        Json p = Json::object();
        p.set("bids_dir", absolute(o.bidsDir));
        p.set("output_dir", absolute(o.outputDir));
        p.set("derivatives", o.derivatives.empty() ? Json() : Json(absolute(o.derivatives)));
        p.set("space", o.derivatives.empty() ? Json() : Json(o.space));
        p.set("cores", cores);
        Json runs = Json::array();
        for (const Job& job : jobs) {
            Json j = Json::object();
            j.set("id", job.id);
            Json e = Json::object();
            for (const auto& [k, v] : job.outName.entities) e.set(k, v);
            j.set("entities", e);
            j.set("inputs", inputsOf(job));
            j.set("voxels", static_cast<long long>(job.voxels));
            j.set("volumes", static_cast<long long>(job.volumes));
            j.set("voxel_volumes", static_cast<long long>(job.voxels * job.volumes));
            j.set("threads", job.threads);
            j.set("mem_mb", static_cast<unsigned long long>((job.memBytes + (1ull << 20) - 1) >> 20));
            // The filters that select this run alone, for one job per run.
            std::vector<std::string> sel = {"--participant-label", job.run.subject};
            if (job.run.nameError.empty()) {
                sel.insert(sel.end(), {"--task", job.run.name.get("task")});
                if (!job.run.session.empty()) sel.insert(sel.end(), {"--session", job.run.session});
                if (job.run.name.has("run")) sel.insert(sel.end(), {"--run", job.run.name.get("run")});
            }
            j.set("select", Json::arrayOf(sel));
            Json outs = Json::object();
            outs.set("bcv", job.out(".bcv"));
            outs.set("vdb", o.noVdb ? Json() : Json(job.out(".vdb")));
            outs.set("activity_nifti", job.out(".nii.gz"));
            outs.set("sidecar", job.out(".json"));
            outs.set("motion", o.prep.realign ? Json(job.motionTable()) : Json());
            outs.set("record", job.record());
            j.set("outputs", outs);
            j.set("up_to_date", upToDate(job, inputsHashOf(job)).has_value());
            j.set("error", job.error.empty() ? Json() : Json(job.error));
            j.set("warnings", Json::arrayOf(job.warnings));
            runs.push(j);
        }
        p.set("runs", runs);
        p.set("warnings", Json::arrayOf(warnings));
        return p;
    }

    int participant() {
        if (!o.skipValidation) validate();
        // Absolute paths in the records, so that resuming does not depend on the working folder.
        const BidsLayout layout(fs::absolute(o.bidsDir).lexically_normal().string());
        std::vector<std::string> warnings;
        const std::vector<BidsRun> runs = select(layout, warnings);
        std::unique_ptr<FmriprepLayout> fmriprep;
        if (!o.derivatives.empty()) {
            fmriprep = std::make_unique<FmriprepLayout>(fs::absolute(o.derivatives).lexically_normal().string());
            const std::vector<std::string> spaces = fmriprep->spaces();
            const std::string space = o.space.substr(0, o.space.find(':'));
            if (std::find(spaces.begin(), spaces.end(), space) == spaces.end())
                throw BidsAppError("--space " + o.space + ": no desc-preproc_bold in that space in " + o.derivatives +
                                   " (spaces found: " + (spaces.empty() ? std::string("none") : joined(spaces)) + ")");
        }
        std::vector<Job> jobs;
        for (const BidsRun& r : runs) jobs.push_back(resolve(r, layout, fmriprep.get()));
        if (o.plan) {
            out << planOf(jobs, warnings).dump(2) << "\n";
            return 0;
        }
        for (const std::string& w : warnings) err << "boldcast bids: warning: " << w << "\n";
        fs::create_directories(fs::path(outputDir) / "logs");
        writeDescription();
        std::vector<RunRecord> records;
        std::set<std::string> participants;
        for (const Job& job : jobs) {
            bool skipped = false;
            records.push_back(runJob(job, skipped));
            participants.insert(job.run.subject);
            if (!skipped)
                for (const std::string& w : records.back().warnings) err << "boldcast bids: warning: " << job.id << ": " << w << "\n";
        }
        int reportErrors = 0;
        if (!o.noReports) {
            // Every record of the participant, this run's and those other jobs left.
            const auto all = readRecords();
            for (const std::string& sub : participants) {
                try {
                    writeParticipantReport(outputDir, sub, recordsOf(all, sub));
                } catch (const Error& e) {
                    err << "boldcast bids: failed: the report of sub-" << sub << ": " << e.what() << "\n";
                    ++reportErrors;
                }
            }
        }
        return reportFailures(records) + reportErrors > 0 ? 1 : 0;
    }

    int group() {
        const auto all = readRecords();
        if (all.empty()) throw BidsAppError(outputDir + "/logs: no run records; run the participant level first");
        std::vector<RunRecord> records;
        std::map<std::string, fs::file_time_type> newest;  // participant -> its newest record
        for (const auto& [r, t] : all) {
            records.push_back(r);
            const std::string sub = r.entities.count("sub") ? r.entities.at("sub") : "";
            if (!newest.count(sub) || newest[sub] < t) newest[sub] = t;
        }
        if (!o.noReports) {
            // Pages the participant level left out (--no-reports), or older than their records.
            std::error_code ec;
            for (const auto& [sub, t] : newest) {
                const fs::path page = fs::path(outputDir) / ("sub-" + sub + ".html");
                if (!fs::is_regular_file(page, ec) || fs::last_write_time(page) < t)
                    writeParticipantReport(outputDir, sub, recordsOf(all, sub));
            }
            writeGroupReport(outputDir, records);
        }
        return reportFailures(records) > 0 ? 1 : 0;
    }
};

}  // namespace

int runBidsApp(const BidsAppOptions& options, std::ostream& out, std::ostream& err) {
    App app(options, out, err);
    app.checkArguments();
    app.outputDir = fs::path(options.outputDir).lexically_normal().string();
    app.cores = options.threads > 0 ? options.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    std::unique_ptr<tbb::global_control> limit;
    if (options.threads > 0)
        limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(options.threads));
    return options.level == "participant" ? app.participant() : app.group();
}

}  // namespace boldcast
