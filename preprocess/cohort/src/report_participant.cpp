// OUTPUT/sub-XX.html: one section per run, its pictures embedded, written atomically.
#include <cctype>
#include <memory>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"
#include "report_parts.h"

namespace boldcast {

namespace report {

namespace {

constexpr int kSheetTiles = 12;
constexpr int kSheetTileSize = 128;

std::string entityName(const std::string& key) {
    if (key == "sub") return "subject";
    if (key == "ses") return "session";
    if (key == "acq") return "acquisition";
    if (key == "ce") return "contrast";
    if (key == "rec") return "reconstruction";
    if (key == "dir") return "direction";
    if (key == "echo") return "echo";
    return key;
}

// "subject 01 · session 2 · task motor · run 1", in BIDS's entity order.
std::string entitiesLine(const RunRecord& run) {
    static const char* const order[] = {"sub", "ses", "task", "acq", "ce", "rec", "dir", "run", "echo", "space"};
    std::string line;
    const auto add = [&](const std::string& k, const std::string& v) {
        line += (line.empty() ? "" : " &middot; ") + escapeHtml(entityName(k)) + " <b>" + escapeHtml(v) + "</b>";
    };
    for (const char* k : order)
        if (const auto it = run.entities.find(k); it != run.entities.end()) add(k, it->second);
    for (const auto& [k, v] : run.entities) {
        bool known = false;
        for (const char* o : order) known = known || k == o;
        if (!known) add(k, v);
    }
    return line;
}

// A JSON value as a table cell: strings as they are, null as "none", the rest as JSON.
std::string cellText(const Json& v) {
    if (v.isString()) return v.asString();
    if (v.isNull()) return "none";
    return v.dump();
}

std::string inputsTable(const RunRecord& run) {
    std::string s = "<h3>Inputs</h3>\n<table class=\"inputs\">\n";
    const bool hasBold = run.inputs.isObject() && run.inputs.has("bold");
    if (!hasBold) s += "<tr><th>bold</th><td class=\"path\">" + escapeHtml(run.bold) + "</td></tr>\n";
    if (run.inputs.isObject())
        for (const auto& [k, v] : run.inputs.members())
            s += "<tr><th>" + escapeHtml(k) + "</th><td class=\"path\">" + escapeHtml(cellText(v)) + "</td></tr>\n";
    return s + "</table>\n";
}

std::string optionsTable(const RunRecord& run) {
    std::string s = "<h3>Options</h3>\n";
    if (!run.options.isObject() || run.options.size() == 0) return s + "<p class=\"options none\">none recorded</p>\n";
    s += "<table class=\"options\">\n";
    for (const auto& [k, v] : run.options.members())
        s += "<tr><th><code>" + escapeHtml(k) + "</code></th><td><code>" + escapeHtml(cellText(v)) + "</code></td></tr>\n";
    return s + "</table>\n";
}

// Prep's time, its stages' and its peak memory, from the summary.
std::string prepTable(const RunRecord& run, const PrepFigures& f) {
    std::string s = "<h3>Prep</h3>\n";
    if (!run.prepSummary.isObject()) return s + "<p class=\"prep none\">no summary (prep did not finish)</p>\n";
    s += "<table class=\"prep\">\n";
    if (f.hasSeconds) s += "<tr><th>total</th><td class=\"num\">" + escapeHtml(shortNumber(f.seconds)) + " s</td></tr>\n";
    if (f.hasPeakRss)
        s += "<tr><th>peak memory</th><td class=\"num\">" + escapeHtml(shortNumber(f.peakRssBytes / (1024.0 * 1024.0))) +
             " MiB</td></tr>\n";
    if (f.hasCensoredVolumes)
        s += "<tr><th>censored volumes</th><td class=\"num\">" + std::to_string(f.censoredVolumes) + "</td></tr>\n";
    if (f.hasCensoredFraction)
        s += "<tr><th>censored fraction</th><td class=\"num\">" + escapeHtml(shortNumber(f.censoredFraction)) + "</td></tr>\n";
    s += "</table>\n";
    const Json* stages = run.prepSummary.find("stages");
    if (stages && stages->isArray() && stages->size() > 0) {
        s += "<table class=\"stages\">\n<tr><th>stage</th><th>seconds</th></tr>\n";
        for (const Json& st : stages->items()) {
            const Json* name = st.isObject() ? st.find("stage") : nullptr;
            const Json* secs = st.isObject() ? st.find("seconds") : nullptr;
            s += "<tr><td>" + escapeHtml(name ? cellText(*name) : st.dump()) + "</td><td class=\"num\">" +
                 escapeHtml(secs && secs->isNumber() ? shortNumber(secs->asNumber()) : "n/a") + "</td></tr>\n";
        }
        s += "</table>\n";
    }
    return s;
}

std::string warningsList(const RunRecord& run) {
    std::string s = "<h3>Warnings</h3>\n";
    if (run.warnings.empty()) return s + "<p class=\"warnings none\">none</p>\n";
    s += "<ul class=\"warnings\">\n";
    for (const std::string& w : run.warnings) s += "<li>" + escapeHtml(w) + "</li>\n";
    return s + "</ul>\n";
}

std::string mm(const Vec3& p) {
    return "(" + shortNumber(p[0], 4) + ", " + shortNumber(p[1], 4) + ", " + shortNumber(p[2], 4) + ") mm";
}

// The pictures and plots of a run whose outputs exist.
std::string runFigures(const std::string& outputDir, const RunRecord& run, const PrepFigures& f) {
    const auto file = BcvFile::open(outputPath(outputDir, run.bcv));
    const RunAnalysis a = analyseRun(*file);
    CpuRenderer renderer(file);
    const std::string units = unitsLabel(a.units);
    const auto stepAt = [&](int64_t t) {
        return "step " + std::to_string(t) + " (t = " + shortNumber(static_cast<double>(t) * a.tr) + " s)";
    };
    std::string s;

    const std::vector<uint8_t> raw = renderCutaway(renderer, a, kCutawaySize);
    keepRowFigures(file->path(), rowFigures(renderer, a, raw));
    const Picture cut = annotatedCutaway(renderer, a, raw, kCutawaySize);
    s += "<figure class=\"cutaway\">" + imgTag(cut, "cutaway", run.id + ": cut-away at " + stepAt(a.peakStep)) + "<figcaption>";
    s += "The peak step, " + escapeHtml(stepAt(a.peakStep)) + ": " + std::to_string(a.suprathreshold[static_cast<size_t>(a.peakStep)]) +
         " voxels past the display threshold (+" + escapeHtml(shortNumber(a.thresholdPos)) + " / -" +
         escapeHtml(shortNumber(a.thresholdNeg)) + " " + escapeHtml(units) + "), the most of any step. ";
    s += a.hasPeak ? "Cut away up to the peak voxel's sagittal plane, x = " + escapeHtml(shortNumber(a.peakWorld[0], 4)) + " mm; "
                   : "No activity anywhere, so no cut; ";
    s += "seen from the subject's left (azimuth -90&deg;, elevation 10&deg;), brain opacity, activity over anatomy.";
    s += "</figcaption></figure>\n";

    const std::vector<int64_t> steps = sheetSteps(a.timesteps, kSheetTiles);
    const Picture sheet = renderContactSheet(renderer, a, steps, kSheetTileSize);
    s += "<figure class=\"sheet\">" + imgTag(sheet, "sheet", run.id + ": contact sheet over time") + "<figcaption>";
    s += "The same scene at " + std::to_string(steps.size()) + " steps spread over the run (" +
         escapeHtml(stepAt(steps.front())) + " to " + escapeHtml(stepAt(steps.back())) + ").";
    s += "</figcaption></figure>\n";

    s += "<figure class=\"timecourse\"";
    if (a.hasPeak)
        s += " data-voxel=\"" + std::to_string(a.peakVoxel[0]) + "," + std::to_string(a.peakVoxel[1]) + "," +
             std::to_string(a.peakVoxel[2]) + "\" data-peak-value=\"" + exactNumber(a.peakValue) + "\"";
    s += ">" + timeCourseSvg(a) + "<figcaption>";
    if (a.hasPeak) {
        s += "Activity at the peak voxel, the one of largest |activity| over the run: voxel (" + std::to_string(a.peakVoxel[0]) +
             ", " + std::to_string(a.peakVoxel[1]) + ", " + std::to_string(a.peakVoxel[2]) + ") at " + escapeHtml(mm(a.peakWorld)) +
             ", " + escapeHtml(shortNumber(a.peakValue)) + " " + escapeHtml(units) + " at " + escapeHtml(stepAt(a.peakValueStep)) + ".";
    } else {
        s += "No voxel has activity at any step.";
    }
    if (!a.events.empty()) s += " Shaded: the task events.";
    if (!a.motion.censored.empty()) s += " Red lines: the " + std::to_string(a.motion.censored.size()) + " censored steps.";
    s += "</figcaption></figure>\n";

    if (a.motion.hasMotion) {
        const int64_t censored = f.hasCensoredVolumes ? f.censoredVolumes : static_cast<int64_t>(a.motion.censored.size());
        const double fraction = f.hasCensoredFraction ? f.censoredFraction
                                                      : static_cast<double>(a.motion.censored.size()) / static_cast<double>(a.timesteps);
        s += "<figure class=\"motion\">" + motionSvg(a) + "<figcaption>";
        s += "Framewise displacement. <span class=\"censoring\">" + std::to_string(censored) + " of " + std::to_string(a.timesteps) +
             " volumes censored (" + escapeHtml(shortNumber(100.0 * fraction)) + " %)</span>";
        s += a.motion.hasFdCensor ? ", those above --fd-censor " + escapeHtml(shortNumber(a.motion.fdCensorMm)) + " mm."
                                  : "; no --fd-censor.";
        if (!a.motion.confoundColumns.empty()) {
            s += " Confounds regressed out:";
            for (size_t i = 0; i < a.motion.confoundColumns.size(); ++i)
                s += (i ? ", " : " ") + std::string("<code>") + escapeHtml(a.motion.confoundColumns[i]) + "</code>";
            s += ".";
        }
        s += "</figcaption></figure>\n";
    }
    if (a.motion.hasParameters) {
        const std::string& source = a.motion.source;
        s += "<figure class=\"motion-parameters\" data-source=\"" + escapeHtml(source) + "\">" + motionParametersSvg(a, false) +
             motionParametersSvg(a, true) + "<figcaption>Head motion, ";
        s += source == "realignment" ? "as prep's realignment estimated it"
             : source == "confounds"  ? "from the confounds table's motion columns"
             : source.empty()         ? "of a source the file does not name"
                                      : "from " + escapeHtml(source);
        s += " (source: <code>" + escapeHtml(source.empty() ? "not recorded" : source) +
             "</code>): translations in mm, rotations in degrees (the file records radians).";
        if (!a.motion.censored.empty()) s += " Red lines: the censored steps.";
        s += "</figcaption></figure>\n";
    }
    return s;
}

std::string runSection(const std::string& outputDir, const RunRecord& run) {
    const PrepFigures f = prepFigures(run.prepSummary, "run record " + run.id);
    std::string s = "<section class=\"run " + std::string(run.ok ? "ok" : "failed") + "\" id=\"" + escapeHtml(run.id) + "\">\n";
    s += "<h2>" + escapeHtml(run.id) + "</h2>\n<p class=\"entities\">" + entitiesLine(run) + "</p>\n";
    if (!run.ok) s += "<p class=\"error\">Failed: " + escapeHtml(run.error) + "</p>\n";
    s += inputsTable(run);
    if (run.ok) {
        s += "<h3>Pictures</h3>\n";
        try {
            s += runFigures(outputDir, run, f);
        } catch (const Error& e) {
            // One unreadable output spoils its run's section, not the participant's page.
            s += "<p class=\"error\">The report could not read this run's outputs: " + escapeHtml(e.what()) + "</p>\n";
        }
    }
    s += optionsTable(run) + prepTable(run, f) + warningsList(run);
    return s + "</section>\n";
}

}  // namespace

void checkParticipantLabel(const std::string& participant) {
    bool ok = !participant.empty();
    for (const char c : participant) ok = ok && std::isalnum(static_cast<unsigned char>(c));
    if (!ok) throw FormatError("participant label", "", participant, "a BIDS label is letters and digits only (no sub- prefix)");
}

}  // namespace report

void writeParticipantReport(const std::string& outputDir, const std::string& participant, const std::vector<RunRecord>& runs) {
    report::checkParticipantLabel(participant);
    for (const RunRecord& r : runs) {
        const auto sub = r.entities.find("sub");
        if (sub == r.entities.end() || sub->second != participant)
            throw FormatError("run record " + r.id, "entities.sub", sub == r.entities.end() ? "" : sub->second,
                              "is not participant " + participant);
    }
    std::string html = report::pageStart("sub-" + participant + ": boldcast report");
    html += "<header>\n<h1>sub-" + report::escapeHtml(participant) + "</h1>\n<p>" + std::to_string(runs.size()) +
            (runs.size() == 1 ? " run" : " runs") + ". <a href=\"index.html\">All participants</a></p>\n<nav>";
    for (const RunRecord& r : runs)
        html += "<a href=\"#" + report::escapeHtml(r.id) + "\"" + (r.ok ? "" : " class=\"failed\"") + ">" + report::escapeHtml(r.id) +
                (r.ok ? "" : " (failed)") + "</a> ";
    html += "</nav>\n</header>\n<main>\n";
    for (const RunRecord& r : runs) html += report::runSection(outputDir, r);
    html += "</main>\n" + report::pageEnd();
    AtomicFile::writeWhole(report::outputPath(outputDir, "sub-" + participant + ".html"), html);
}

}  // namespace boldcast
