// OUTPUT/index.html, OUTPUT/group.tsv and its sidecar OUTPUT/group.json: one row per run.
#include <memory>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"
#include "report_parts.h"

namespace boldcast {

namespace report {

namespace {

// What a row shows of a run: the record's figures and, for a run whose outputs can be
// read, its peak and thumbnail.
struct GroupRow {
    const RunRecord* run = nullptr;
    std::string status;  // "ok", "failed" (the record's), "unreadable" (ok, but its outputs cannot be read)
    std::string error;
    PrepFigures prep;
    bool hasPeak = false;
    double peakValue = 0.0;
    std::string units;
    bool hasCensoredFraction = false;
    double censoredFraction = 0.0;
    Picture thumbnail;
};

GroupRow groupRow(const std::string& outputDir, const RunRecord& run) {
    GroupRow row;
    row.run = &run;
    row.status = run.ok ? "ok" : "failed";
    row.error = run.error;
    row.prep = prepFigures(run.prepSummary, "run record " + run.id);
    row.hasCensoredFraction = row.prep.hasCensoredFraction;
    row.censoredFraction = row.prep.censoredFraction;
    if (!run.ok) return row;
    try {
        const std::string path = outputPath(outputDir, run.bcv);
        RowFigures f;
        if (!keptRowFigures(path, f)) {
            const auto file = BcvFile::open(path);
            const RunAnalysis a = analyseRun(*file, false);
            CpuRenderer renderer(file);
            f = rowFigures(renderer, a, renderCutaway(renderer, a, kCutawaySize));
        }
        row.hasPeak = true;  // an all-zero run's peak is 0: measured, not missing
        row.peakValue = f.peakValue;
        row.units = f.units;
        if (!row.hasCensoredFraction && f.censoring) {
            row.hasCensoredFraction = true;
            row.censoredFraction = static_cast<double>(f.censoredSteps) / static_cast<double>(f.timesteps);
        }
        row.thumbnail = f.thumbnail;
    } catch (const Error& e) {
        row.status = "unreadable";
        row.error = e.what();
    }
    return row;
}

std::string entity(const RunRecord& run, const std::string& key) {
    const auto it = run.entities.find(key);
    return it == run.entities.end() ? std::string() : it->second;
}

// A TSV cell: "n/a" when empty; tabs and line breaks (an error message's) as spaces.
std::string tsvCell(const std::string& text) {
    if (text.empty()) return "n/a";
    std::string out = text;
    for (char& c : out)
        if (c == '\t' || c == '\n' || c == '\r') c = ' ';
    return out;
}

std::string tsv(const std::vector<GroupRow>& rows) {
    std::string s = "participant_id\tsession_id\ttask\trun\tspace\tstatus\tpeak_value\tunits\tcensored_fraction\tprep_seconds\tn_warnings\terror\n";
    for (const GroupRow& r : rows) {
        const RunRecord& run = *r.run;
        const std::string sub = entity(run, "sub"), ses = entity(run, "ses");
        const std::vector<std::string> cells = {
            sub.empty() ? "" : "sub-" + sub,
            ses.empty() ? "" : "ses-" + ses,
            entity(run, "task"),
            entity(run, "run"),
            entity(run, "space"),
            r.status,
            r.hasPeak ? exactNumber(r.peakValue) : "",
            r.units,
            r.hasCensoredFraction ? exactNumber(r.censoredFraction) : "",
            r.prep.hasSeconds ? exactNumber(r.prep.seconds) : "",
            std::to_string(run.warnings.size()),
            r.error,
        };
        for (size_t i = 0; i < cells.size(); ++i) s += (i ? "\t" : "") + tsvCell(cells[i]);
        s += "\n";
    }
    return s;
}

Json column(const std::string& description) {
    Json c = Json::object();
    c.set("Description", description);
    return c;
}

// The BIDS sidecar of group.tsv: what each column holds.
Json tsvSidecar() {
    Json j = Json::object();
    j.set("participant_id", column("The participant, sub-<label>."));
    j.set("session_id", column("The session, ses-<label>; n/a for a dataset without sessions."));
    j.set("task", column("The task label of the run."));
    j.set("run", column("The run index; n/a when the run has none."));
    j.set("space", column("The space of the fMRIPrep derivatives used; n/a for raw BIDS input."));
    Json status = column("Whether the run's outputs are there.");
    Json levels = Json::object();
    levels.set("ok", "prep finished and its outputs were read for the report");
    levels.set("failed", "the run failed (its input or prep); error says why");
    levels.set("unreadable", "prep finished but the report could not read its .bcv; error says why");
    status.set("Levels", levels);
    j.set("status", status);
    j.set("peak_value", column("The activity of largest magnitude over the run, signed, in the units of the units column "
                               "(the peak voxel of the participant's report)."));
    Json units = column("The units of peak_value, as prep's --units: z (z score), psc (% signal change) or diff (difference).");
    j.set("units", units);
    Json censored = column("The fraction of the run's volumes censored by --fd-censor; n/a when prep did not censor.");
    censored.set("Units", "fraction (0..1)");
    j.set("censored_fraction", censored);
    Json seconds = column("Prep's wall time for the run.");
    seconds.set("Units", "s");
    j.set("prep_seconds", seconds);
    j.set("n_warnings", column("How many warnings the run left (its sidecar's and prep's); the participant's report lists them."));
    j.set("error", column("Why the run failed or could not be read, naming the file and the entity; n/a for a run that is ok."));
    return j;
}

std::string htmlTable(const std::vector<GroupRow>& rows) {
    std::string s = "<table class=\"group\">\n<tr><th>picture</th><th>run</th><th>status</th><th>peak</th>"
                    "<th>censored fraction</th><th>prep time</th><th>warnings</th></tr>\n";
    for (const GroupRow& r : rows) {
        const RunRecord& run = *r.run;
        const std::string link = escapeHtml(participantPage(run));
        s += "<tr class=\"" + escapeHtml(r.status) + "\" id=\"" + escapeHtml(run.id) + "\">";
        s += "<td>" + (r.thumbnail.png.empty() ? std::string() : "<a href=\"" + link + "\">" + imgTag(r.thumbnail, "thumbnail", run.id) + "</a>") +
             "</td>";
        s += "<td><a href=\"" + link + "\"><code>" + escapeHtml(run.id) + "</code></a></td>";
        s += "<td class=\"status\">" + escapeHtml(r.status);
        if (!r.error.empty()) s += "<p class=\"error\">" + escapeHtml(r.error) + "</p>";
        s += "</td>";
        s += "<td class=\"num peak\">" + (r.hasPeak ? escapeHtml(shortNumber(r.peakValue)) + " " + escapeHtml(unitsLabel(r.units)) : "n/a") + "</td>";
        s += "<td class=\"num censored\">" + (r.hasCensoredFraction ? escapeHtml(shortNumber(r.censoredFraction)) : "n/a") + "</td>";
        s += "<td class=\"num seconds\">" + (r.prep.hasSeconds ? escapeHtml(shortNumber(r.prep.seconds)) + " s" : "n/a") + "</td>";
        s += "<td class=\"warnings\">";
        if (run.warnings.empty()) {
            s += "0";
        } else {
            s += "<details><summary>" + std::to_string(run.warnings.size()) + "</summary><ul class=\"warnings\">";
            for (const std::string& w : run.warnings) s += "<li>" + escapeHtml(w) + "</li>";
            s += "</ul></details>";
        }
        s += "</td></tr>\n";
    }
    return s + "</table>\n";
}

}  // namespace

}  // namespace report

void writeGroupReport(const std::string& outputDir, const std::vector<RunRecord>& runs) {
    std::vector<report::GroupRow> rows;
    for (const RunRecord& r : runs) rows.push_back(report::groupRow(outputDir, r));
    size_t ok = 0;
    for (const report::GroupRow& r : rows) ok += r.status == "ok";
    std::string html = report::pageStart("boldcast: group report");
    html += "<header>\n<h1>Group report</h1>\n<p>" + std::to_string(rows.size()) + (rows.size() == 1 ? " run: " : " runs: ") +
            std::to_string(ok) + " ok, " + std::to_string(rows.size() - ok) +
            " not. Peak: the activity of largest magnitude over the run, in the run's units. The table is also "
            "<a href=\"group.tsv\">group.tsv</a>.</p>\n</header>\n<main>\n";
    html += report::htmlTable(rows) + "</main>\n" + report::pageEnd();
    // Each file whole or not at all; the table before the page that links to it.
    AtomicFile::writeWhole(report::outputPath(outputDir, "group.tsv"), report::tsv(rows));
    AtomicFile::writeWhole(report::outputPath(outputDir, "group.json"), report::tsvSidecar().dump(2) + "\n");
    AtomicFile::writeWhole(report::outputPath(outputDir, "index.html"), html);
}

}  // namespace boldcast
