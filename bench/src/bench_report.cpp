#include "boldcast/bench_report.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <memory>
#include <set>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"
#include "chart.h"

namespace boldcast::bench {

namespace {

namespace fs = std::filesystem;

// resultsFromJson is given a parsed document, not a path: errors name the file it is always written as.
constexpr const char* kResultsFile = "results.json";

// ---------------------------------------------------------------- JSON

Json machineToJson(const Machine& m) {
    Json j = Json::object();
    j.set("cpu", m.cpu);
    j.set("cores", m.cores);
    j.set("gl_renderer", m.glRenderer);
    j.set("gl_version", m.glVersion);
    j.set("date", m.date);
    j.set("version", m.version);
    j.set("suite", m.suite);
    return j;
}

Json cellToJson(const Cell& c) {
    Json j = Json::object();
    j.set("dataset", c.dataset);
    j.set("scene", c.scene);
    j.set("backend", c.backend);
    j.set("skip", c.skip);
    j.set("ert", c.ert);
    j.set("width", c.width);
    j.set("height", c.height);
    j.set("frames", c.frames);
    j.set("ms_median", c.msMedian);
    j.set("ms_min", c.msMin);
    j.set("ms_max", c.msMax);
    j.set("ms_p10", c.msP10);
    j.set("ms_p90", c.msP90);
    j.set("fps_median", c.fpsMedian);
    j.set("samples_per_ray", c.samplesPerRay);
    j.set("visible_brick_fraction", c.visibleBrickFraction);
    j.set("speedup", c.speedup);
    j.set("sample_reduction", c.sampleReduction);
    j.set("max_abs_diff", c.maxAbsDiff);
    j.set("mean_abs_diff", c.meanAbsDiff);
    j.set("reuse", c.reuse);
    j.set("pixels_redrawn_fraction", c.pixelsRedrawnFraction);
    j.set("ideal_speedup", c.idealSpeedup);
    return j;
}

Json metricToJson(const Metric& m) {
    Json j = Json::object();
    j.set("name", m.name);
    j.set("what", m.what);
    j.set("value", m.value);
    j.set("unit", m.unit);
    j.set("reference", m.reference);
    j.set("reference_what", m.referenceWhat);
    return j;
}

// A JSON value as it appears in an error message, cut short when long.
std::string preview(const Json& v) {
    std::string s = v.dump();
    if (s.size() > 40) s = s.substr(0, 37) + "...";
    return s;
}

// One JSON object of results.json, read field by field; `where` ("cells[2]")
// places it in the document so an error names the exact field.
class ObjectReader {
public:
    ObjectReader(const Json& object, std::string where) : object_(object), where_(std::move(where)) {
        if (!object_.isObject()) throw FormatError(kResultsFile, where_, preview(object_), "must be a JSON object");
    }

    std::string field(const std::string& key) const { return where_.empty() ? key : where_ + "." + key; }

    const Json& get(const std::string& key) const {
        const Json* v = object_.find(key);
        if (!v) throw FormatError(kResultsFile, field(key), "", "missing");
        return *v;
    }

    std::string string(const std::string& key) const {
        const Json& v = get(key);
        if (!v.isString()) throw FormatError(kResultsFile, field(key), preview(v), "must be a string");
        return v.asString();
    }

    // null reads as NaN: Json::dump writes non-finite numbers as null.
    double number(const std::string& key) const {
        const Json& v = get(key);
        if (v.isNull()) return std::numeric_limits<double>::quiet_NaN();
        if (!v.isNumber()) throw FormatError(kResultsFile, field(key), preview(v), "must be a number");
        return v.asNumber();
    }

    int integer(const std::string& key) const {
        const Json& v = get(key);
        const bool isInt = v.isNumber() && v.asNumber() == std::floor(v.asNumber()) &&
                           v.asNumber() >= std::numeric_limits<int>::min() &&
                           v.asNumber() <= std::numeric_limits<int>::max();
        if (!isInt) throw FormatError(kResultsFile, field(key), preview(v), "must be an integer");
        return static_cast<int>(v.asNumber());
    }

    bool flag(const std::string& key) const {
        const Json& v = get(key);
        if (!v.isBool()) throw FormatError(kResultsFile, field(key), preview(v), "must be true or false");
        return v.asBool();
    }

    const Json& array(const std::string& key) const {
        const Json& v = get(key);
        if (!v.isArray()) throw FormatError(kResultsFile, field(key), preview(v), "must be an array");
        return v;
    }

private:
    const Json& object_;
    std::string where_;
};

Machine machineFromJson(const ObjectReader& in) {
    Machine m;
    m.cpu = in.string("cpu");
    m.cores = in.integer("cores");
    m.glRenderer = in.string("gl_renderer");
    m.glVersion = in.string("gl_version");
    m.date = in.string("date");
    m.version = in.string("version");
    m.suite = in.string("suite");
    return m;
}

Cell cellFromJson(const ObjectReader& in) {
    Cell c;
    c.dataset = in.string("dataset");
    c.scene = in.string("scene");
    c.backend = in.string("backend");
    c.skip = in.flag("skip");
    c.ert = in.flag("ert");
    c.width = in.integer("width");
    c.height = in.integer("height");
    c.frames = in.integer("frames");
    c.msMedian = in.number("ms_median");
    c.msMin = in.number("ms_min");
    c.msMax = in.number("ms_max");
    c.msP10 = in.number("ms_p10");
    c.msP90 = in.number("ms_p90");
    c.fpsMedian = in.number("fps_median");
    c.samplesPerRay = in.number("samples_per_ray");
    c.visibleBrickFraction = in.number("visible_brick_fraction");
    c.speedup = in.number("speedup");
    c.sampleReduction = in.number("sample_reduction");
    c.maxAbsDiff = in.integer("max_abs_diff");
    c.meanAbsDiff = in.number("mean_abs_diff");
    c.reuse = in.flag("reuse");
    c.pixelsRedrawnFraction = in.number("pixels_redrawn_fraction");
    c.idealSpeedup = in.number("ideal_speedup");
    return c;
}

Metric metricFromJson(const ObjectReader& in) {
    Metric m;
    m.name = in.string("name");
    m.what = in.string("what");
    m.value = in.number("value");
    m.unit = in.string("unit");
    m.reference = in.number("reference");
    m.referenceWhat = in.string("reference_what");
    return m;
}

std::string indexed(const std::string& key, size_t i) { return key + "[" + std::to_string(i) + "]"; }

// ---------------------------------------------------------------- text formatting

std::string fixed(double v, int decimals) {
    if (!std::isfinite(v)) return "—";
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    return buf;
}

// A ratio against a baseline; 0 (or less) means there was none to compare with.
std::string ratio(double v) { return std::isfinite(v) && v > 0 ? fixed(v, 2) + "×" : "—"; }

std::string percent(double fraction) { return std::isfinite(fraction) ? fixed(fraction * 100, 1) + "%" : "—"; }

// About four significant digits without an exponent for everyday magnitudes:
// 412.3 MB/s, 12.34 s, 1.234 s; very small values in %g form.
std::string readable(double v) {
    if (!std::isfinite(v)) return "—";
    const double a = std::fabs(v);
    if (a == 0) return "0";
    if (a >= 1000) return fixed(v, 0);
    if (a >= 1) return fixed(v, 3 - static_cast<int>(std::floor(std::log10(a))));
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

// Plain text inside Markdown: characters that would start markup (or split a
// table cell) are escaped; line breaks become spaces.
std::string mdText(const std::string& s) {
    std::string out;
    for (const char ch : s) {
        if (ch == '\n' || ch == '\r') {
            out += ' ';
            continue;
        }
        if (ch != '\0' && std::strchr("\\`*_|<>[]", ch)) out += '\\';
        out += ch;
    }
    return out;
}

// An identifier in a code span when it can be one inside a table cell.
std::string mdCode(const std::string& s) {
    if (s.empty() || s.find_first_of("`|\n\r") != std::string::npos) return mdText(s);
    return "`" + s + "`";
}

std::string join(const std::vector<std::string>& parts, const std::string& separator) {
    std::string out;
    for (size_t i = 0; i < parts.size(); ++i) out += (i ? separator : "") + parts[i];
    return out;
}

std::string coresText(int cores) { return cores > 0 ? std::to_string(cores) + " cores" : "cores unknown"; }

std::string glText(const Machine& m) {
    if (m.glRenderer.empty()) return "no GL";
    return "GL " + m.glRenderer + (m.glVersion.empty() ? "" : " (" + m.glVersion + ")");
}

// CPU, cores, GL renderer or "no GL", date, version, suite: what the numbers depend on.
std::string machineLine(const Machine& m) {
    std::vector<std::string> parts{m.cpu.empty() ? "CPU unknown" : m.cpu, coresText(m.cores), glText(m)};
    if (!m.date.empty()) parts.push_back(m.date);
    if (!m.version.empty()) parts.push_back("boldcast " + m.version);
    if (!m.suite.empty()) parts.push_back("suite " + m.suite);
    return join(parts, ", ");
}

std::vector<std::string> datasetsInOrder(const Results& r) {
    std::vector<std::string> names;
    for (const Cell& c : r.cells)
        if (std::find(names.begin(), names.end(), c.dataset) == names.end()) names.push_back(c.dataset);
    return names;
}

std::string onOff(bool on) { return on ? "on" : "off"; }

std::string tableRow(const std::vector<std::string>& cells) { return "| " + join(cells, " | ") + " |\n"; }

std::string cellRow(const Cell& c) {
    const bool ideal = std::isfinite(c.idealSpeedup) && c.idealSpeedup > 0;
    return tableRow({mdText(c.scene), mdText(c.backend), onOff(c.skip), onOff(c.ert), onOff(c.reuse), fixed(c.fpsMedian, 1),
                     fixed(c.msMedian, 1) + " (" + fixed(c.msP10, 1) + "–" + fixed(c.msP90, 1) + ")",
                     fixed(c.samplesPerRay, 1), percent(c.visibleBrickFraction), percent(c.pixelsRedrawnFraction),
                     ratio(c.speedup), ratio(c.sampleReduction), ideal ? ratio(c.idealSpeedup) : "—",
                     std::to_string(c.maxAbsDiff)});
}

std::string datasetSection(const Results& r, const std::string& dataset) {
    std::vector<const Cell*> cells;
    for (const Cell& c : r.cells)
        if (c.dataset == dataset) cells.push_back(&c);
    std::string md = "## " + (dataset.empty() ? std::string("(unnamed dataset)") : mdText(dataset)) + "\n\n";
    const Cell& first = *cells.front();
    const bool uniform = std::all_of(cells.begin(), cells.end(), [&](const Cell* c) {
        return c->width == first.width && c->height == first.height && c->frames == first.frames;
    });
    md += uniform ? std::to_string(first.width) + "×" + std::to_string(first.height) + " pixels, " +
                        std::to_string(first.frames) + " timed frames per cell.\n\n"
                  : std::string("Image size and frame count differ between cells (see results.csv).\n\n");
    md += tableRow({"scene", "backend", "skip", "ERT", "reuse", "fps (median)", "ms/frame median (p10–p90)", "samples/ray",
                    "visible bricks", "pixels drawn", "speed-up", "sample reduction", "ideal (reuse)", "max \\|Δ\\|"});
    md += "|:--|:--|:-:|:-:|:-:|--:|--:|--:|--:|--:|--:|--:|--:|--:|\n";
    for (const Cell* c : cells) md += cellRow(*c);
    return md + "\n";
}

std::string metricsSection(const std::vector<Metric>& metrics) {
    std::string md = "## Measurements\n\n";
    md += tableRow({"measurement", "value", "reference", "value / reference"});
    md += "|:--|--:|:--|--:|\n";
    for (const Metric& m : metrics) {
        const std::string unit = m.unit.empty() ? "" : " " + mdText(m.unit);
        const bool compared = std::isfinite(m.reference) && m.reference > 0;
        std::string reference = "—";
        if (compared)
            reference = readable(m.reference) + unit +
                        (m.referenceWhat.empty() ? "" : " (" + mdText(m.referenceWhat) + ")");
        md += tableRow({mdCode(m.name) + (m.what.empty() ? "" : ": " + mdText(m.what)), readable(m.value) + unit,
                        reference, compared ? ratio(m.value / m.reference) : "—"});
    }
    return md + "\n";
}

// ---------------------------------------------------------------- CSV

std::string csvField(const std::string& s) {
    if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
    std::string out = "\"";
    for (const char ch : s) out += ch == '"' ? std::string("\"\"") : std::string(1, ch);
    return out + "\"";
}

// Shortest form that reads back to the same double; empty for NaN and infinities.
std::string csvNumber(double v) {
    if (!std::isfinite(v)) return "";
    char buf[64];
    const auto end = std::to_chars(buf, buf + sizeof buf, v).ptr;
    return std::string(buf, end);
}

std::string csvRow(const std::vector<std::string>& fields) {
    std::vector<std::string> quoted;
    for (const std::string& f : fields) quoted.push_back(csvField(f));
    return join(quoted, ",") + "\n";
}

std::string resultsCsv(const Results& r) {
    std::string csv = csvRow({"cpu", "cores", "gl_renderer", "gl_version", "date", "version", "suite", "dataset",
                              "scene", "backend", "skip", "ert", "width", "height", "frames", "ms_median", "ms_min",
                              "ms_max", "ms_p10", "ms_p90", "fps_median", "samples_per_ray",
                              "visible_brick_fraction", "speedup", "sample_reduction", "max_abs_diff",
                              "mean_abs_diff", "reuse", "pixels_redrawn_fraction", "ideal_speedup"});
    const Machine& m = r.machine;
    for (const Cell& c : r.cells)
        csv += csvRow({m.cpu, std::to_string(m.cores), m.glRenderer, m.glVersion, m.date, m.version, m.suite,
                       c.dataset, c.scene, c.backend, c.skip ? "true" : "false", c.ert ? "true" : "false",
                       std::to_string(c.width), std::to_string(c.height), std::to_string(c.frames),
                       csvNumber(c.msMedian), csvNumber(c.msMin), csvNumber(c.msMax), csvNumber(c.msP10),
                       csvNumber(c.msP90), csvNumber(c.fpsMedian), csvNumber(c.samplesPerRay),
                       csvNumber(c.visibleBrickFraction), csvNumber(c.speedup), csvNumber(c.sampleReduction),
                       std::to_string(c.maxAbsDiff), csvNumber(c.meanAbsDiff), c.reuse ? "true" : "false",
                       csvNumber(c.pixelsRedrawnFraction), csvNumber(c.idealSpeedup)});
    return csv;
}

// ---------------------------------------------------------------- charts

// [A-Za-z0-9_-] only, so any dataset name makes a plain file name.
std::string fileSafe(const std::string& name) {
    std::string out;
    for (const char ch : name) {
        const bool safe = (ch >= 'A' && ch <= 'Z') || (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') ||
                          ch == '_' || ch == '-';
        out += safe ? ch : '_';
    }
    return out.empty() ? "unnamed" : out;
}

enum class Quantity { Fps, Samples };

BarChart chartFor(const Results& r, const std::string& dataset, Quantity q) {
    BarChart chart;
    const bool fps = q == Quantity::Fps;
    chart.title = (dataset.empty() ? std::string("(unnamed dataset)") : dataset) + ": " +
                  (fps ? "frames per second (median)" : "samples per ray") + ", early ray termination on";
    chart.subtitle = (r.machine.cpu.empty() ? "CPU unknown" : r.machine.cpu) + ", " + coresText(r.machine.cores) +
                     ", " + (r.machine.glRenderer.empty() ? "no GL" : r.machine.glRenderer);
    std::vector<std::string> footer;
    if (!r.machine.version.empty()) footer.push_back("boldcast " + r.machine.version);
    if (!r.machine.suite.empty()) footer.push_back("suite " + r.machine.suite);
    if (!r.machine.date.empty()) footer.push_back(r.machine.date);
    chart.footer = join(footer, ", ");
    chart.unit = fps ? "fps" : "samples / ray";
    chart.valueDecimals = 1;
    // One group per (scene, backend) in the order the cells came; the first cell
    // of each skip setting gives its bar.
    for (const Cell& c : r.cells) {
        if (c.dataset != dataset || !c.ert) continue;
        // A scene measured with reuse on and off (the still one) has a group for each.
        const std::string label = c.reuse ? c.scene : c.scene + ", full redraw";
        auto it = std::find_if(chart.groups.begin(), chart.groups.end(),
                               [&](const BarGroup& g) { return g.label == label && g.sublabel == c.backend; });
        if (it == chart.groups.end()) {
            chart.groups.push_back({label, c.backend});
            it = chart.groups.end() - 1;
        }
        double& bar = c.skip ? it->skipOn : it->skipOff;
        if (std::isnan(bar)) bar = fps ? c.fpsMedian : c.samplesPerRay;
    }
    return chart;
}

// ---------------------------------------------------------------- files

// The report's files, each written under a temporary name of its own beside its final
// one (AtomicFile) and renamed only once every file is complete: no file is ever seen
// half written, and a failure while writing leaves the directory as it was.
class StagedFiles {
public:
    // A text file's whole content.
    void text(const fs::path& finalPath, const std::string& content) {
        files_.push_back(std::make_unique<AtomicFile>(finalPath.string()));
        files_.back()->write(content);
    }
    // The temporary for a writer that opens files by name; it keeps the extension, which
    // image writers go by.
    std::string byName(const fs::path& finalPath) {
        files_.push_back(std::make_unique<AtomicFile>(finalPath.string(), finalPath.extension().string()));
        return files_.back()->handOver();
    }
    std::vector<std::string> commit() {
        // What a rename cannot replace fails the whole report before anything is renamed.
        for (const auto& f : files_) {
            std::error_code ec;
            if (fs::is_directory(f->path(), ec)) throw IoError(f->path(), "exists and is a directory, not a file");
        }
        std::vector<std::string> written;
        for (const auto& f : files_) {
            f->commit();
            written.push_back(f->path());
        }
        return written;
    }

private:
    std::vector<std::unique_ptr<AtomicFile>> files_;
};

}  // namespace

Json toJson(const Results& r) {
    Json cells = Json::array();
    for (const Cell& c : r.cells) cells.push(cellToJson(c));
    Json metrics = Json::array();
    for (const Metric& m : r.metrics) metrics.push(metricToJson(m));
    Json j = Json::object();
    j.set("machine", machineToJson(r.machine));
    j.set("cells", std::move(cells));
    j.set("metrics", std::move(metrics));
    j.set("notes", Json::arrayOf(r.notes));
    return j;
}

Results resultsFromJson(const Json& j) {
    const ObjectReader top(j, "");
    Results r;
    r.machine = machineFromJson(ObjectReader(top.get("machine"), "machine"));
    const Json& cells = top.array("cells");
    for (size_t i = 0; i < cells.size(); ++i)
        r.cells.push_back(cellFromJson(ObjectReader(cells[i], indexed("cells", i))));
    const Json& metrics = top.array("metrics");
    for (size_t i = 0; i < metrics.size(); ++i)
        r.metrics.push_back(metricFromJson(ObjectReader(metrics[i], indexed("metrics", i))));
    const Json& notes = top.array("notes");
    for (size_t i = 0; i < notes.size(); ++i) {
        if (!notes[i].isString())
            throw FormatError(kResultsFile, indexed("notes", i), preview(notes[i]), "must be a string");
        r.notes.push_back(notes[i].asString());
    }
    return r;
}

std::string markdownReport(const Results& r) {
    std::string md = "# boldcast bench\n\n";
    md += "**Machine:** " + mdText(machineLine(r.machine)) + "\n\n";
    if (r.cells.empty()) {
        md += "No render cells were run.\n\n";
    } else {
        md += "Speed-up and sample reduction compare each row with the same scene and backend with skipping and "
              "ERT both off; max |Δ| is the largest channel difference (0–255) of the last frame's image from "
              "that baseline's.\n\n";
        for (const std::string& dataset : datasetsInOrder(r)) md += datasetSection(r, dataset);
    }
    if (!r.metrics.empty()) md += metricsSection(r.metrics);
    if (!r.notes.empty()) {
        md += "## Notes\n\n";
        for (const std::string& note : r.notes) md += "- " + mdText(note) + "\n";
        md += "\n";
    }
    // One trailing newline, however the last section ended.
    while (md.size() >= 2 && md[md.size() - 1] == '\n' && md[md.size() - 2] == '\n') md.pop_back();
    return md;
}

std::vector<std::string> writeReport(const Results& r, const std::string& dir) {
    const fs::path root = dir.empty() ? fs::path(".") : fs::path(dir);
    std::error_code ec;
    fs::create_directories(root, ec);
    if (ec) throw IoError(root.string(), "cannot create the directory: " + ec.message());
    if (!fs::is_directory(root, ec)) throw IoError(root.string(), "exists and is not a directory");

    StagedFiles files;
    files.text(root / "results.json", toJson(r).dump(2) + "\n");
    files.text(root / "results.csv", resultsCsv(r));
    files.text(root / "results.md", markdownReport(r));

    std::set<std::string> usedNames;
    for (const std::string& dataset : datasetsInOrder(r)) {
        // Distinct datasets can sanitize alike ("a/b", "a b"): number the later ones.
        const std::string safe = fileSafe(dataset);
        std::string name = safe;
        for (int k = 2; !usedNames.insert(name).second; ++k) name = safe + "_" + std::to_string(k);
        for (const Quantity q : {Quantity::Fps, Quantity::Samples}) {
            const fs::path png = root / ((q == Quantity::Fps ? "fps_" : "samples_") + name + ".png");
            writeBarChartPng(chartFor(r, dataset, q), files.byName(png), png.string());
        }
    }
    return files.commit();
}

}  // namespace boldcast::bench
