// The cohort reports over a simulated, prepped run: the participant page's structure
// (its run named, its pictures decodable PNG, its options, warnings and plots with the
// file's values), the motion plots exactly when the .bcv records motion (and its
// parameters), a failed run's error, the group table's values, and escaping.
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/image_memory.h"
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
#include "boldcast/report.h"
#include "boldcast/simulate.h"
#include "test_paths.h"

using namespace boldcast;
namespace fs = std::filesystem;

namespace {

const char* const kHostile = "<script>alert('x')</script> & \"quoted\"";

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    REQUIRE(in);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

size_t countOf(const std::string& text, const std::string& what) {
    size_t n = 0;
    for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + what.size())) ++n;
    return n;
}

// The text between `open` (found from `from`) and the next `close`.
std::string between(const std::string& text, const std::string& open, const std::string& close, size_t from = 0) {
    const size_t a = text.find(open, from);
    REQUIRE(a != std::string::npos);
    const size_t b = text.find(close, a + open.size());
    REQUIRE(b != std::string::npos);
    return text.substr(a + open.size(), b - a - open.size());
}

// The section of the run `id`.
std::string section(const std::string& html, const std::string& id) {
    const std::string tag = "id=\"" + id + "\">";
    INFO("section " << id);
    const size_t a = html.find(tag);
    REQUIRE(a != std::string::npos);
    const size_t start = html.rfind("<section", a);
    REQUIRE(start != std::string::npos);
    const size_t end = html.find("</section>", a);
    REQUIRE(end != std::string::npos);
    return html.substr(start, end - start);
}

std::vector<std::string> words(const std::string& text) {
    std::istringstream s(text);
    std::vector<std::string> out;
    for (std::string w; s >> w;) out.push_back(w);
    return out;
}

std::vector<uint8_t> unbase64(const std::string& text) {
    std::vector<uint8_t> out;
    uint32_t acc = 0;
    int bits = 0;
    for (const char c : text) {
        int v = 0;
        if (c >= 'A' && c <= 'Z') v = c - 'A';
        else if (c >= 'a' && c <= 'z') v = c - 'a' + 26;
        else if (c >= '0' && c <= '9') v = c - '0' + 52;
        else if (c == '+') v = 62;
        else if (c == '/') v = 63;
        else if (c == '=') break;
        else FAIL("not base64: character " << int(c));
        acc = acc << 6 | static_cast<uint32_t>(v);
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            out.push_back(static_cast<uint8_t>(acc >> bits & 0xff));
        }
    }
    return out;
}

struct Img {
    int width = 0, height = 0;  // the tag's attributes
    std::vector<uint8_t> png;
};

// Every <img> of `html`: its size attributes and its data: URI's bytes.
std::vector<Img> images(const std::string& html) {
    std::vector<Img> out;
    for (size_t at = html.find("<img "); at != std::string::npos; at = html.find("<img ", at + 1)) {
        const std::string tag = html.substr(at, html.find('>', at) - at);
        Img img;
        img.width = std::stoi(between(tag, "width=\"", "\""));
        img.height = std::stoi(between(tag, "height=\"", "\""));
        img.png = unbase64(between(tag, "src=\"data:image/png;base64,", "\""));
        out.push_back(img);
    }
    return out;
}

// The PNG signature and the IHDR chunk's size, read by hand.
void checkPngHeader(const std::vector<uint8_t>& png, int width, int height) {
    const uint8_t signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    REQUIRE(png.size() > 33);
    CHECK(std::equal(signature, signature + 8, png.begin()));
    CHECK(std::string(png.begin() + 12, png.begin() + 16) == "IHDR");
    const auto be32 = [&](size_t i) { return int(png[i]) << 24 | int(png[i + 1]) << 16 | int(png[i + 2]) << 8 | int(png[i + 3]); };
    CHECK(be32(16) == width);
    CHECK(be32(20) == height);
}

// A simulated seed run prepped with its events into OUTPUT/sub-<sub>/func/.
struct PreppedRun {
    std::string output, bcvRelative;
    Json summary;
    PrepOptions options;
};

PreppedRun prepRun(const std::string& root, const std::string& sub) {
    PreppedRun p;
    const std::string sim = root + "/sim";
    SimulateOptions so;
    so.seed = 3;
    so.structural = "analytic";  // Colin27 doubles the simulation's time, and the reports read any head
    const SimulatedRun run = simulateRun(so);
    // Uncompressed: gzip would take longer than prep.
    fs::create_directories(sim);
    writeNifti(sim + "/func.nii", run.functional);
    writeNifti(sim + "/struct.nii", run.structural);
    std::ofstream events(sim + "/events.tsv");
    events << "onset\tduration\ttrial_type\n";
    for (const Event& e : run.events) events << e.onset << "\t" << e.duration << "\t" << (e.trialType.empty() ? "task" : e.trialType) << "\n";
    events.close();
    REQUIRE(events);
    p.output = root + "/out";
    fs::create_directories(p.output + "/sub-" + sub + "/func");
    p.bcvRelative = "sub-" + sub + "/func/sub-" + sub + "_task-motor_run-1_desc-activity.bcv";
    PrepOptions& po = p.options;
    po.func = sim + "/func.nii";
    po.structural = sim + "/struct.nii";
    po.events = sim + "/events.tsv";
    po.output = p.output + "/" + p.bcvRelative;
    po.realign = false;  // a still run with no motion record: the tests add the records they need
    po.quiet = true;
    po.progress = false;
    p.summary = runPrep(po);
    return p;
}

RunRecord record(const PreppedRun& p, const std::string& sub, const std::string& run) {
    RunRecord r;
    r.id = "sub-" + sub + "_task-motor_run-" + run;
    r.entities = {{"sub", sub}, {"task", "motor"}, {"run", run}};
    r.bold = p.options.func;
    r.inputs.set("bold", p.options.func);
    r.inputs.set("t1w", p.options.structural);
    r.inputs.set("events", p.options.events);
    r.inputs.set("confounds", Json());
    r.bcv = p.bcvRelative;
    r.ok = true;
    r.prepSummary = p.summary;
    r.options.set("mode", "events");
    r.options.set("fwhm_mm", 5.0);
    r.options.set("units", "z");
    r.options.set("t_threshold", 3.1);
    r.options.set("min_cluster", 10);
    r.options.set("confound_strategy", Json());
    r.warnings = {"TaskName in the sidecar differs from the file name's task", kHostile};
    r.inputsHash = "0123abcd";
    return r;
}

// The run's activity, every step, from the file itself.
std::vector<FloatVolume> allSteps(const BcvFile& f) {
    std::vector<FloatVolume> steps;
    for (int64_t t = 0; t < f.timesteps(); ++t) steps.push_back(f.stepActivity(t));
    return steps;
}

// `from` rewritten with `motion` and activity.censored in its metadata (as prep writes
// them with confounds), to `to`.
void withMotion(const std::string& from, const std::string& to, const Json& motion, const std::vector<int64_t>& censored) {
    const auto f = BcvFile::open(from);
    BcvWriter w(to);
    w.setStructural(f->structuralVolume());
    w.beginActivity(f->functionalGrid(), f->timesteps(), f->trSeconds());
    for (int64_t t = 0; t < f->timesteps(); ++t) w.addStep(f->stepActivity(t).voxels.data(), f->stepInfo(t).timeSeconds);
    Json extra = Json::object();
    for (const auto& [k, v] : f->metadata().members()) {
        if (k == "format" || k == "version" || k == "structural" || k == "functional" || k == "bricks") continue;
        if (k != "activity") {
            extra.set(k, v);
            continue;
        }
        Json a = Json::object();
        for (const auto& [ak, av] : v.members())
            if (ak != "dtype" && ak != "codec" && ak != "quantization" && ak != "range" && ak != "stored_bytes" && ak != "raw_bytes")
                a.set(ak, av);
        a.set("censored", Json::arrayOf(censored));
        extra.set("activity", a);
    }
    extra.set("motion", motion);
    w.finish(extra);
}

}  // namespace

TEST_CASE("reports: a participant's page names its run, embeds its pictures, lists its options and warnings, and plots its peak") {
    const std::string root = test::scratchDir("report_page");
    const PreppedRun p = prepRun(root, "01");
    const RunRecord r = record(p, "01", "1");
    writeParticipantReport(p.output, "01", {r});
    const std::string html = readText(p.output + "/sub-01.html");
    const std::string s = section(html, r.id);
    CHECK(s.find("<h2>" + r.id + "</h2>") != std::string::npos);
    // Offline: no address but the SVG namespace's, and no script.
    CHECK(countOf(html, "http://") == countOf(html, "xmlns=\"http://www.w3.org/2000/svg\""));
    CHECK(html.find("https://") == std::string::npos);
    CHECK(html.find("<script") == std::string::npos);

    // The pictures: the 480 px cut-away and the contact sheet, each a PNG of its tag's size.
    const std::vector<Img> imgs = images(s);
    REQUIRE(imgs.size() == 2);
    CHECK(imgs[0].width == 480);
    CHECK(imgs[0].height == 480);
    for (const Img& img : imgs) {
        checkPngHeader(img.png, img.width, img.height);
        const DecodedImage d = decodePng(img.png, "embedded png");
        CHECK(d.width == img.width);
        CHECK(d.height == img.height);
        CHECK(d.channels == 3);
    }
    // The cut through the peak voxel's plane shows activity: warm or cool pixels, not only gray.
    const DecodedImage cut = decodePng(imgs[0].png, "cut-away");
    size_t coloured = 0;
    for (size_t i = 0; i + 2 < cut.pixels.size(); i += 3) {
        const int rr = cut.pixels[i], gg = cut.pixels[i + 1], bb = cut.pixels[i + 2];
        coloured += std::abs(rr - gg) > 40 || std::abs(bb - gg) > 40;
    }
    CHECK(coloured > 200);

    // The peak step the cut-away shows: the step with the most voxels past the display threshold.
    const auto f = BcvFile::open(p.output + "/" + r.bcv);
    const std::vector<FloatVolume> steps = allSteps(*f);
    const double thr = f->metadata()["activity"]["default_threshold"].asNumber();
    int64_t peakStep = 0;
    uint64_t most = 0;
    float largest = 0;
    for (size_t t = 0; t < steps.size(); ++t) {
        uint64_t n = 0;
        for (const float v : steps[t].voxels) {
            n += std::fabs(v) >= thr;
            largest = std::max(largest, std::fabs(v));
        }
        if (n > most) {
            most = n;
            peakStep = static_cast<int64_t>(t);
        }
    }
    REQUIRE(most > 0);
    CHECK(s.find("cut-away at step " + std::to_string(peakStep) + " ") != std::string::npos);
    CHECK(s.find("s): " + std::to_string(most) + " voxels past the display threshold") != std::string::npos);

    // The time course: one point a step, its values the file's at the peak voxel, whose
    // largest |activity| is the run's.
    const std::string tc = between(s, "<figure class=\"timecourse\"", "</figure>");
    const std::vector<std::string> voxel = words([&] {
        std::string v = between(tc, "data-voxel=\"", "\"");
        std::replace(v.begin(), v.end(), ',', ' ');
        return v;
    }());
    REQUIRE(voxel.size() == 3);
    const int64_t i = std::stoll(voxel[0]), j = std::stoll(voxel[1]), k = std::stoll(voxel[2]);
    const std::string polyline = between(tc, "<polyline class=\"series\"", "/>");
    const std::vector<std::string> values = words(between(polyline, "data-values=\"", "\""));
    const std::vector<std::string> points = words(between(polyline, "points=\"", "\""));
    REQUIRE(static_cast<int64_t>(values.size()) == f->timesteps());
    CHECK(points.size() == values.size());
    double atVoxel = 0.0, shown = 0.0;
    for (size_t t = 0; t < steps.size(); ++t) {
        const float v = steps[t].at(i, j, k);
        CHECK(std::strtod(values[t].c_str(), nullptr) == static_cast<double>(v));
        atVoxel = std::max(atVoxel, std::fabs(static_cast<double>(v)));
        shown = std::max(shown, std::fabs(std::strtod(values[t].c_str(), nullptr)));
    }
    CHECK(shown == atVoxel);
    CHECK(atVoxel == static_cast<double>(largest));
    CHECK(std::fabs(std::strtod(between(tc, "data-peak-value=\"", "\"").c_str(), nullptr)) == atVoxel);
    CHECK(tc.find("time (s)") != std::string::npos);
    CHECK(tc.find("activity (z)") != std::string::npos);
    CHECK(tc.find(" mm, ") != std::string::npos);  // the peak's world coordinates in the caption
    // The display threshold line, and the events the file records shaded.
    CHECK(tc.find("class=\"threshold\" data-value=\"" + Json(thr).dump() + "\"") != std::string::npos);
    CHECK(countOf(tc, "<rect class=\"event\"") == f->metadata()["activity"]["events"].size());
    // No confounds: no motion plot, no censored steps.
    CHECK(s.find("class=\"motion\"") == std::string::npos);
    CHECK(tc.find("class=\"censored\"") == std::string::npos);

    // Every option, prep's stages and the warnings, escaped.
    const std::string options = between(s, "<table class=\"options\">", "</table>");
    for (const auto& [key, value] : r.options.members()) {
        INFO(key);
        CHECK(options.find("<th><code>" + key + "</code></th>") != std::string::npos);
    }
    CHECK(options.find("<code>events</code>") != std::string::npos);
    CHECK(options.find("<code>none</code>") != std::string::npos);  // confound_strategy: null
    const std::string stages = between(s, "<table class=\"stages\">", "</table>");
    CHECK(countOf(stages, "<tr><td>") == p.summary["stages"].size());
    CHECK(s.find("peak memory") != std::string::npos);
    const std::string warnings = between(s, "<ul class=\"warnings\">", "</ul>");
    CHECK(countOf(warnings, "<li>") == 2);
    CHECK(warnings.find("&lt;script&gt;alert(&#39;x&#39;)&lt;/script&gt; &amp; &quot;quoted&quot;") != std::string::npos);
}

TEST_CASE("reports: the motion plots appear exactly when the .bcv records motion (the parameters' panels when it has them), and a failed run shows its error and no picture") {
    const std::string root = test::scratchDir("report_motion");
    const PreppedRun p = prepRun(root, "02");
    const RunRecord plain = record(p, "02", "1");
    RunRecord moved = record(p, "02", "2");
    moved.bcv = "sub-02/func/sub-02_task-motor_run-2_desc-activity.bcv";
    const int64_t T = BcvFile::open(p.output + "/" + p.bcvRelative)->timesteps();
    Json fd = Json::array();
    fd.push(Json());  // the first volume's n/a
    const std::vector<int64_t> censored = {17, 40, 41, 90};
    for (int64_t t = 1; t < T; ++t)
        fd.push(std::find(censored.begin(), censored.end(), t) != censored.end() ? 0.9 + 0.01 * static_cast<double>(t % 5) : 0.1);
    Json motion = Json::object();
    motion.set("framewise_displacement", fd);
    motion.set("fd_censor_mm", 0.5);
    motion.set("confound_columns", Json::arrayOf(std::vector<std::string>{"trans_x", "rot_z"}));
    withMotion(p.output + "/" + p.bcvRelative, p.output + "/" + moved.bcv, motion, censored);
    moved.prepSummary.set("censored_volumes", static_cast<long long>(censored.size()));
    moved.prepSummary.set("censored_fraction", static_cast<double>(censored.size()) / static_cast<double>(T));
    // A motion record of the wrong length: its run's section names the file and the field.
    RunRecord broken = record(p, "02", "4");
    broken.bcv = "sub-02/func/sub-02_task-motor_run-4_desc-activity.bcv";
    Json shortMotion = motion;
    shortMotion.set("framewise_displacement", Json::arrayOf(std::vector<double>{0.1, 0.2}));
    withMotion(p.output + "/" + p.bcvRelative, p.output + "/" + broken.bcv, shortMotion, censored);
    // With realignment's parameters: trans_x a ramp, rot_z a sine (radians), the others small steps.
    RunRecord realigned = record(p, "02", "5");
    realigned.bcv = "sub-02/func/sub-02_task-motor_run-5_desc-activity.bcv";
    std::array<std::vector<double>, 6> params;
    for (int64_t t = 0; t < T; ++t) {
        const double x = static_cast<double>(t);
        params[0].push_back(0.01 * x);
        params[1].push_back(-0.2 + 0.001 * static_cast<double>(t % 3));
        params[2].push_back(0.5);
        params[3].push_back(0.002 * static_cast<double>(t % 2));
        params[4].push_back(-0.001 * x / static_cast<double>(T));
        params[5].push_back(0.02 * std::sin(0.1 * x));
    }
    const char* const names[6] = {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"};
    Json withParams = motion;
    Json pj = Json::object();
    for (size_t k = 0; k < 6; ++k) pj.set(names[k], Json::arrayOf(params[k]));
    withParams.set("parameters", pj);
    withParams.set("source", "realignment");
    withMotion(p.output + "/" + p.bcvRelative, p.output + "/" + realigned.bcv, withParams, censored);
    RunRecord failed = record(p, "02", "3");
    failed.ok = false;
    failed.bcv.clear();
    failed.prepSummary = Json();
    failed.error = "sub-02/func/sub-02_task-motor_run-3_bold.json: RepetitionTime: missing (run sub-02_task-motor_run-3)";
    writeParticipantReport(p.output, "02", {plain, moved, failed, broken, realigned});
    const std::string html = readText(p.output + "/sub-02.html");

    CHECK(section(html, plain.id).find("class=\"motion\"") == std::string::npos);
    const std::string s = section(html, moved.id);
    REQUIRE(countOf(s, "<figure class=\"motion\">") == 1);
    const std::string m = between(s, "<figure class=\"motion\">", "</figure>");
    // One point a step with an FD (not the n/a), the censoring line, the censored volumes marked.
    CHECK(static_cast<int64_t>(words(between(m, "<polyline class=\"fd\" points=\"", "\"")).size()) == T - 1);
    CHECK(m.find("class=\"threshold\" data-value=\"0.5\"") != std::string::npos);
    CHECK(countOf(m, "<circle class=\"censored\"") == censored.size());
    for (const int64_t t : censored) CHECK(m.find("<circle class=\"censored\" data-step=\"" + std::to_string(t) + "\"") != std::string::npos);
    CHECK(m.find("4 of " + std::to_string(T) + " volumes censored") != std::string::npos);
    CHECK(m.find("framewise displacement (mm)") != std::string::npos);
    CHECK(m.find("<code>trans_x</code>") != std::string::npos);
    // The censored steps marked on the time course too.
    const std::string tc = between(s, "<figure class=\"timecourse\"", "</figure>");
    CHECK(countOf(tc, "<line class=\"censored\"") == censored.size());
    CHECK(images(s).size() == 2);
    // No parameters, no plot of them.
    CHECK(s.find("motion-parameters") == std::string::npos);
    CHECK(section(html, plain.id).find("motion-parameters") == std::string::npos);

    // With them: a translations panel (mm) and a rotations panel (degrees), one line a parameter,
    // one point a step, the file's values, the censored steps marked, the source named.
    const std::string r = section(html, realigned.id);
    REQUIRE(countOf(r, "<figure class=\"motion-parameters\"") == 1);
    const std::string mp = between(r, "<figure class=\"motion-parameters\"", "</figure>");
    CHECK(mp.find("data-source=\"realignment\"") != std::string::npos);
    CHECK(mp.find("<code>realignment</code>") != std::string::npos);
    CHECK(countOf(mp, "<svg class=\"motion-parameters translations\"") == 1);
    CHECK(countOf(mp, "<svg class=\"motion-parameters rotations\"") == 1);
    CHECK(mp.find("translation (mm)") != std::string::npos);
    CHECK(mp.find("rotation (degrees)") != std::string::npos);
    for (const std::string panel : {"translations", "rotations"}) {
        const std::string svg = between(mp, "<svg class=\"motion-parameters " + panel + "\"", "</svg>");
        CHECK(countOf(svg, "<polyline class=\"param ") == 3);
        CHECK(countOf(svg, "<line class=\"censored\"") == censored.size());
    }
    for (size_t k = 0; k < 6; ++k) {
        INFO(names[k]);
        const std::string line = between(mp, std::string("data-parameter=\"") + names[k] + "\"", "/>");
        const double scale = std::strtod(between(line, "data-scale=\"", "\"").c_str(), nullptr);
        CHECK(scale == Approx(k < 3 ? 1.0 : 180.0 / 3.14159265358979323846));
        const std::vector<std::string> values = words(between(line, "data-values=\"", "\""));
        const std::vector<std::string> points = words(between(line, "points=\"", "\""));
        REQUIRE(static_cast<int64_t>(values.size()) == T);
        REQUIRE(points.size() == values.size());
        // The points: x a step apart, y the value times the scale on one linear axis (down is less).
        std::vector<double> xs, ys;
        for (size_t t = 0; t < points.size(); ++t) {
            CHECK(std::strtod(values[t].c_str(), nullptr) == params[k][t]);
            const size_t comma = points[t].find(',');
            REQUIRE(comma != std::string::npos);
            xs.push_back(std::strtod(points[t].substr(0, comma).c_str(), nullptr));
            ys.push_back(std::strtod(points[t].substr(comma + 1).c_str(), nullptr));
        }
        const double dx = (xs.back() - xs.front()) / static_cast<double>(T - 1);
        size_t lo = 0, hi = 0;
        for (size_t t = 0; t < ys.size(); ++t) {
            CHECK(xs[t] == Approx(xs.front() + dx * static_cast<double>(t)).margin(0.01));
            if (params[k][t] < params[k][lo]) lo = t;
            if (params[k][t] > params[k][hi]) hi = t;
        }
        if (params[k][hi] == params[k][lo]) {
            // A constant: one height.
            for (const double y : ys) CHECK(y == ys.front());
            continue;
        }
        const double perUnit = (ys[hi] - ys[lo]) / ((params[k][hi] - params[k][lo]) * scale);
        CHECK(perUnit < 0);
        for (size_t t = 0; t < ys.size(); ++t)
            CHECK(ys[t] == Approx(ys[lo] + perUnit * (params[k][t] - params[k][lo]) * scale).margin(0.01));
    }
    // The rotations panel's axis is in degrees: rot_z reaches 0.02 rad = 1.15 degrees, so its top
    // tick reads 1 (in radians it would read 0.02).
    const std::string rotations = between(mp, "<svg class=\"motion-parameters rotations\"", "</svg>");
    double topTick = -1e9;
    const std::string tickOpen = "text-anchor=\"end\" dominant-baseline=\"middle\">";
    for (size_t at = rotations.find(tickOpen); at != std::string::npos; at = rotations.find(tickOpen, at + 1))
        topTick = std::max(topTick, std::strtod(rotations.c_str() + at + tickOpen.size(), nullptr));
    CHECK(topTick == 1.0);

    const std::string bad = section(html, failed.id);
    CHECK(bad.find("class=\"run failed\"") != std::string::npos);
    CHECK(bad.find("<p class=\"error\">Failed: " + failed.error + "</p>") != std::string::npos);
    CHECK(bad.find("<img") == std::string::npos);
    CHECK(bad.find("<svg") == std::string::npos);
    CHECK(bad.find("<table class=\"options\">") != std::string::npos);

    const std::string wrong = section(html, broken.id);
    CHECK(wrong.find("<p class=\"error\">The report could not read this run's outputs: " + p.output + "/" + broken.bcv +
                     ": metadata motion.framewise_displacement = 2 values: must have one value per step (" + std::to_string(T) +
                     ")</p>") != std::string::npos);
    CHECK(wrong.find("<img") == std::string::npos);
}

TEST_CASE("reports: group.tsv has one row per run with the records' values, and index.html links each run and shows its picture") {
    const std::string root = test::scratchDir("report_group");
    const PreppedRun p = prepRun(root, "01");
    const RunRecord a = record(p, "01", "1");
    // A second participant with a copy of the outputs, censoring recorded by prep.
    RunRecord b = record(p, "02", "1");
    b.bcv = "sub-02/func/sub-02_task-motor_run-1_desc-activity.bcv";
    fs::create_directories(p.output + "/sub-02/func");
    fs::copy_file(p.output + "/" + a.bcv, p.output + "/" + b.bcv);
    b.prepSummary.set("censored_fraction", 0.125);
    b.warnings = {};
    b.entities["ses"] = "pre";
    b.id = "sub-02_ses-pre_task-motor_run-1";
    RunRecord c = record(p, "03", "1");
    c.ok = false;
    c.bcv.clear();
    c.prepSummary = Json();
    c.error = "sub-03/func/sub-03_task-motor_run-1_bold.nii.gz: dim[4] = 1:\ta run needs more than one volume";
    c.warnings = {kHostile};
    writeGroupReport(p.output, {a, b, c});

    // The file's largest |activity|, signed.
    const auto f = BcvFile::open(p.output + "/" + a.bcv);
    float peak = 0;
    for (int64_t t = 0; t < f->timesteps(); ++t)
        for (const float v : f->stepActivity(t).voxels)
            if (std::fabs(v) > std::fabs(peak)) peak = v;

    std::istringstream tsv(readText(p.output + "/group.tsv"));
    std::vector<std::vector<std::string>> rows;
    for (std::string line; std::getline(tsv, line);) {
        std::vector<std::string> cells;
        std::istringstream l(line);
        for (std::string cell; std::getline(l, cell, '\t');) cells.push_back(cell);
        rows.push_back(cells);
    }
    REQUIRE(rows.size() == 4);
    const std::vector<std::string> header = {"participant_id", "session_id", "task", "run", "space", "status", "peak_value",
                                             "units", "censored_fraction", "prep_seconds", "n_warnings", "error"};
    CHECK(rows[0] == header);
    for (const auto& row : rows) CHECK(row.size() == header.size());
    const std::string seconds = Json(p.summary["seconds"].asNumber()).dump();
    CHECK(rows[1] == std::vector<std::string>{"sub-01", "n/a", "motor", "1", "n/a", "ok", Json(double(peak)).dump(), "z", "n/a",
                                              seconds, "2", "n/a"});
    CHECK(rows[2] == std::vector<std::string>{"sub-02", "ses-pre", "motor", "1", "n/a", "ok", Json(double(peak)).dump(), "z",
                                              "0.125", seconds, "0", "n/a"});
    CHECK(rows[3][0] == "sub-03");
    CHECK(rows[3][5] == "failed");
    CHECK(rows[3][6] == "n/a");
    CHECK(rows[3][9] == "n/a");
    CHECK(rows[3][10] == "1");
    std::string error = c.error;
    std::replace(error.begin(), error.end(), '\t', ' ');
    CHECK(rows[3][11] == error);
    const Json sidecar = Json::parse(readText(p.output + "/group.json"), "group.json");
    for (const std::string& col : header) CHECK(sidecar.has(col));

    const std::string html = readText(p.output + "/index.html");
    CHECK(countOf(html, "<tr class=\"") == 3);
    CHECK(html.find("<a href=\"sub-01.html#" + a.id + "\"><code>" + a.id + "</code></a>") != std::string::npos);
    CHECK(html.find("<a href=\"sub-02.html#" + b.id + "\"><code>" + b.id + "</code></a>") != std::string::npos);
    const std::vector<Img> thumbs = images(html);
    REQUIRE(thumbs.size() == 2);  // the failed run has none
    for (const Img& img : thumbs) {
        checkPngHeader(img.png, img.width, img.height);
        CHECK(decodePng(img.png, "thumbnail").width == img.width);
    }
    const std::string failedRow = between(html, "<tr class=\"failed\"", "</tr>");
    CHECK(failedRow.find("<img") == std::string::npos);
    CHECK(failedRow.find("dim[4] = 1:") != std::string::npos);
    CHECK(failedRow.find("<details><summary>1</summary>") != std::string::npos);
    CHECK(html.find("<script") == std::string::npos);
    CHECK(html.find("&lt;script&gt;") != std::string::npos);
    const std::string peakCell = between(between(html, "<tr class=\"ok\" id=\"" + a.id + "\">", "</tr>"), "<td class=\"num peak\">", "</td>");
    CHECK(peakCell.find(" z") != std::string::npos);
    CHECK(std::fabs(std::strtod(peakCell.c_str(), nullptr) - peak) <= 0.01 * std::fabs(peak));

    // A page made in this process keeps its run's row for the index: the same picture as
    // one drawn afresh; and a .bcv written since is read again.
    writeParticipantReport(p.output, "01", {a});
    writeGroupReport(p.output, {a, b, c});
    CHECK(images(readText(p.output + "/index.html"))[0].png == thumbs[0].png);
    const int64_t T = f->timesteps();
    Json motion = Json::object();
    motion.set("framewise_displacement", Json::arrayOf(std::vector<double>(static_cast<size_t>(T), 0.1)));
    motion.set("fd_censor_mm", 0.5);
    withMotion(p.output + "/" + a.bcv, p.output + "/rewritten.bcv", motion, {5, 6});
    fs::rename(p.output + "/rewritten.bcv", p.output + "/" + a.bcv);
    writeGroupReport(p.output, {a, b, c});
    const std::string again = readText(p.output + "/group.tsv");
    CHECK(again.find("\tz\t" + Json(2.0 / static_cast<double>(T)).dump() + "\t") != std::string::npos);
}

TEST_CASE("reports: a bad participant label or a run of another participant is an error naming it, and no page is written") {
    const std::string out = test::scratchDir("report_labels");
    RunRecord r;
    r.id = "sub-01_task-motor";
    r.entities = {{"sub", "01"}, {"task", "motor"}};
    try {
        writeParticipantReport(out, "../01", {r});
        FAIL("accepted the label ../01");
    } catch (const FormatError& e) {
        CHECK(e.value() == "../01");
    }
    try {
        writeParticipantReport(out, "02", {r});
        FAIL("accepted a run of sub-01 on sub-02's page");
    } catch (const FormatError& e) {
        CHECK(e.file() == "run record sub-01_task-motor");
        CHECK(e.field() == "entities.sub");
        CHECK(e.value() == "01");
    }
    CHECK(fs::is_empty(out));
}

TEST_CASE("reports: an ok run whose .bcv is missing is named in its section and its row, and the rest is written") {
    const std::string out = test::scratchDir("report_missing");
    RunRecord r;
    r.id = "sub-04_task-motor";
    r.entities = {{"sub", "04"}, {"task", "motor"}};
    r.ok = true;
    r.bcv = "sub-04/func/gone.bcv";
    writeParticipantReport(out, "04", {r});
    const std::string s = section(readText(out + "/sub-04.html"), r.id);
    CHECK(s.find("<p class=\"error\">The report could not read this run's outputs: ") != std::string::npos);
    CHECK(s.find("gone.bcv") != std::string::npos);
    CHECK(s.find("<img") == std::string::npos);
    writeGroupReport(out, {r});
    const std::string tsv = readText(out + "/group.tsv");
    CHECK(tsv.find("\tunreadable\t") != std::string::npos);
    CHECK(tsv.find("gone.bcv") != std::string::npos);
}
