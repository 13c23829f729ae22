// `boldcast bench` outputs: results.json round trip and its errors, the Markdown
// report, the CSV, the PNG charts and how the files are written.
#include <catch2/catch.hpp>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <string>
#include <vector>

#include "boldcast/bench_report.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "test_paths.h"

namespace {

namespace fs = std::filesystem;
using namespace boldcast;
using namespace boldcast::bench;

using Rgb = std::array<uint8_t, 3>;
// The chart layout (bench/src/chart.h): plot x in [90, 970), x axis on row 470,
// n groups of width 880 / n, bars b = min(80, 0.3 w) wide, 8 pixels apart.
constexpr Rgb kSkipOnColour{31, 119, 180};
constexpr Rgb kSkipOffColour{255, 127, 14};
constexpr Rgb kWhite{255, 255, 255};
constexpr int kAxisRow = 470;

Cell makeCell(const std::string& dataset, const std::string& scene, const std::string& backend, bool skip, bool ert,
              double msMedian, double samplesPerRay) {
    Cell c;
    c.dataset = dataset;
    c.scene = scene;
    c.backend = backend;
    c.skip = skip;
    c.ert = ert;
    c.width = 512;
    c.height = 384;
    c.frames = 60;
    c.msMedian = msMedian;
    c.msMin = msMedian * 0.9;
    c.msMax = msMedian * 1.3;
    c.msP10 = msMedian * 0.95;
    c.msP90 = msMedian * 1.1;
    c.fpsMedian = 1000.0 / msMedian;
    c.samplesPerRay = samplesPerRay;
    c.visibleBrickFraction = skip ? 0.3149 : 1.0;
    c.speedup = 1.7;
    c.sampleReduction = 2.25;
    c.maxAbsDiff = skip ? 1 : 0;
    c.meanAbsDiff = skip ? 0.0123 : 0.0;
    return c;
}

// Two datasets; colin27 has two (scene, backend) groups with ERT on plus a baseline.
Results makeResults() {
    Results r;
    r.machine.cpu = "Intel(R) Xeon(R) Gold 6338 CPU @ 2.00GHz";
    r.machine.cores = 16;
    r.machine.glRenderer = "NVIDIA H100 PCIe/PCIe/SSE2";
    r.machine.glVersion = "4.6.0 NVIDIA 535.104.05";
    r.machine.date = "2025-03-01T12:00:00Z";
    r.machine.version = "0.5.0";
    r.machine.suite = "quick";

    Cell mip = makeCell("colin27", "mip", "cpu", true, true, 12.34, 45.27);
    mip.msMin = 0.1 + 0.2;  // not exactly representable: the round trip must keep every bit
    mip.msP10 = 11.96;
    mip.msP90 = 13.04;
    mip.visibleBrickFraction = 0.3149;
    mip.speedup = 3.104;
    mip.sampleReduction = 4.196;
    mip.maxAbsDiff = 2;
    r.cells.push_back(mip);
    r.cells.push_back(makeCell("colin27", "mip", "cpu", false, true, 20.0, 90.5));
    r.cells.push_back(makeCell("colin27", "mip", "cpu", false, false, 38.3, 190.0));
    r.cells.push_back(makeCell("colin27", "dvr", "gl", true, true, 2.5, 30.0));
    r.cells.push_back(makeCell("colin27", "dvr", "gl", false, true, 4.0, 60.0));
    r.cells.push_back(makeCell("synthetic 4d", "dvr", "cpu", true, true, 50.0, 12.5));
    r.cells.push_back(makeCell("synthetic 4d", "dvr", "cpu", false, true, 80.0, 25.0));
    // The still scene: a full redraw and a reusing cell with its ideal.
    Cell full = makeCell("played", "still", "cpu", true, true, 40.0, 25.0);
    full.reuse = false;
    r.cells.push_back(full);
    Cell reuse = makeCell("played", "still", "cpu", true, true, 4.0, 25.0);
    reuse.pixelsRedrawnFraction = 0.125;
    reuse.idealSpeedup = 12.5;
    r.cells.push_back(reuse);

    Metric read;
    read.name = "nifti_read_throughput";
    read.what = "readNifti of colin27 func.nii.gz";
    read.value = 412.345;
    read.unit = "MB/s";
    read.reference = 380.1;
    read.referenceWhat = "zlib gunzip of the same file";
    r.metrics.push_back(read);
    Metric prep;
    prep.name = "prep_time";
    prep.what = "boldcast prep of colin27";
    prep.value = 1.5;
    prep.unit = "s";
    r.metrics.push_back(prep);

    r.notes = {"gl backend skipped for synthetic 4d: --quick", "peers missing: vtk"};
    return r;
}

void checkSameResults(const Results& a, const Results& b) {
#define SAME(field) CHECK(a.field == b.field)
    SAME(machine.cpu);
    SAME(machine.cores);
    SAME(machine.glRenderer);
    SAME(machine.glVersion);
    SAME(machine.date);
    SAME(machine.version);
    SAME(machine.suite);
    REQUIRE(a.cells.size() == b.cells.size());
    for (size_t i = 0; i < a.cells.size(); ++i) {
        INFO("cell " << i);
        SAME(cells[i].dataset);
        SAME(cells[i].scene);
        SAME(cells[i].backend);
        SAME(cells[i].skip);
        SAME(cells[i].ert);
        SAME(cells[i].width);
        SAME(cells[i].height);
        SAME(cells[i].frames);
        SAME(cells[i].msMedian);
        SAME(cells[i].msMin);
        SAME(cells[i].msMax);
        SAME(cells[i].msP10);
        SAME(cells[i].msP90);
        SAME(cells[i].fpsMedian);
        SAME(cells[i].samplesPerRay);
        SAME(cells[i].visibleBrickFraction);
        SAME(cells[i].speedup);
        SAME(cells[i].sampleReduction);
        SAME(cells[i].reuse);
        SAME(cells[i].pixelsRedrawnFraction);
        SAME(cells[i].idealSpeedup);
        SAME(cells[i].maxAbsDiff);
        SAME(cells[i].meanAbsDiff);
    }
    REQUIRE(a.metrics.size() == b.metrics.size());
    for (size_t i = 0; i < a.metrics.size(); ++i) {
        INFO("metric " << i);
        SAME(metrics[i].name);
        SAME(metrics[i].what);
        SAME(metrics[i].value);
        SAME(metrics[i].unit);
        SAME(metrics[i].reference);
        SAME(metrics[i].referenceWhat);
    }
    SAME(notes);
#undef SAME
}

// `object` without `key`, the other members in their order.
Json withoutKey(const Json& object, const std::string& key) {
    Json out = Json::object();
    for (const auto& [k, v] : object.members())
        if (k != key) out.set(k, v);
    return out;
}

// `object` with `key` replaced by `value`.
Json withKey(Json object, const std::string& key, Json value) {
    object.set(key, std::move(value));
    return object;
}

// The results document with cells[index] replaced.
Json withCell(const Json& results, size_t index, const Json& cell) {
    Json cells = Json::array();
    for (size_t i = 0; i < results["cells"].size(); ++i) cells.push(i == index ? cell : results["cells"][i]);
    return withKey(results, "cells", cells);
}

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    REQUIRE(in);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::vector<std::string> lines(const std::string& text) {
    std::vector<std::string> out;
    size_t start = 0;
    for (size_t nl; (nl = text.find('\n', start)) != std::string::npos; start = nl + 1)
        out.push_back(text.substr(start, nl - start));
    if (start < text.size()) out.push_back(text.substr(start));
    return out;
}

std::vector<std::string> filesIn(const std::string& dir) {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

struct Image {
    int width = 0, height = 0, channels = 0;
    OIIO::TypeDesc format;
    std::vector<uint8_t> pixels;

    Rgb at(int x, int y) const {
        const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(width) + static_cast<size_t>(x)) * 3;
        return {pixels[i], pixels[i + 1], pixels[i + 2]};
    }
    size_t nonWhite(int y0, int y1) const {
        size_t n = 0;
        for (int y = y0; y < y1; ++y)
            for (int x = 0; x < width; ++x) n += at(x, y) != kWhite;
        return n;
    }
    // Rows of `colour` standing on the x axis in column x.
    int barHeight(int x, Rgb colour) const {
        int h = 0;
        while (kAxisRow - 1 - h >= 0 && at(x, kAxisRow - 1 - h) == colour) ++h;
        return h;
    }
};

Image readImage(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
    REQUIRE(in);
    const OIIO::ImageSpec& spec = in->spec();
    Image img;
    img.width = spec.width;
    img.height = spec.height;
    img.channels = spec.nchannels;
    img.format = spec.format;
    REQUIRE(img.channels == 3);
    img.pixels.resize(static_cast<size_t>(img.width) * static_cast<size_t>(img.height) * 3);
    REQUIRE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, img.pixels.data()));
    return img;
}

// Sets an environment variable for one test, restoring it afterwards.
class ScopedEnv {
public:
    ScopedEnv(const char* name, const char* value) : name_(name) {
        if (const char* old = std::getenv(name)) old_ = old;
        ::setenv(name, value, 1);
    }
    ~ScopedEnv() {
        if (old_) ::setenv(name_.c_str(), old_->c_str(), 1);
        else ::unsetenv(name_.c_str());
    }
    ScopedEnv(const ScopedEnv&) = delete;
    ScopedEnv& operator=(const ScopedEnv&) = delete;

private:
    std::string name_;
    std::optional<std::string> old_;
};

// The colin27 fps chart: groups (mip, cpu) centred at x 310 and (dvr, gl) at 750,
// bars 80 wide: skip on over [c - 84, c - 4), skip off over [c + 4, c + 84).
void checkColinFpsChart(const Image& img, const Results& r) {
    REQUIRE(img.width == 1000);
    REQUIRE(img.height == 560);
    CHECK(img.format == OIIO::TypeDesc::UINT8);
    CHECK(img.nonWhite(0, img.height) > 5000);
    CHECK(img.nonWhite(0, 60) > 300);  // the title and the machine line
    CHECK(img.nonWhite(kAxisRow + 5, kAxisRow + 50) > 100);  // the group labels
    for (const int centre : {310, 750}) {
        INFO("group centred at x " << centre);
        CHECK(img.at(centre - 44, kAxisRow - 3) == kSkipOnColour);
        CHECK(img.at(centre + 44, kAxisRow - 3) == kSkipOffColour);
        CHECK(img.at(centre, kAxisRow - 3) != kSkipOnColour);  // the gap between the bars
        CHECK(img.at(centre, kAxisRow - 3) != kSkipOffColour);
    }
    // Bar heights in proportion to the values (to the rounding of a pixel each).
    const double on = r.cells[0].fpsMedian, off = r.cells[1].fpsMedian;
    const int hOn = img.barHeight(310 - 44, kSkipOnColour), hOff = img.barHeight(310 + 44, kSkipOffColour);
    REQUIRE(hOff > 20);
    CHECK(hOn > hOff);
    CHECK(std::abs(hOn / static_cast<double>(hOff) - on / off) < 2.0 / hOff);
    // The value label over the skip-on bar.
    size_t label = 0;
    for (int y = kAxisRow - hOn - 25; y < kAxisRow - hOn - 2; ++y)
        for (int x = 310 - 84; x < 310 - 4; ++x) label += img.at(x, y) != kWhite;
    CHECK(label > 20);
}

}  // namespace

TEST_CASE("bench results round-trip through results.json exactly", "[bench]") {
    const Results r = makeResults();
    const Json j = toJson(r);
    CHECK(j["machine"]["gl_renderer"].asString() == r.machine.glRenderer);
    CHECK(j["cells"][0]["ms_median"].asNumber() == 12.34);
    CHECK(j["cells"][0]["visible_brick_fraction"].asNumber() == 0.3149);
    CHECK(j["metrics"][0]["reference_what"].asString() == "zlib gunzip of the same file");
    const Results back = resultsFromJson(Json::parse(j.dump(2), "results.json"));
    checkSameResults(r, back);
    CHECK(toJson(back) == j);
}

TEST_CASE("bench resultsFromJson names the missing or malformed key", "[bench]") {
    const Json good = toJson(makeResults());
    auto messageOf = [](const Json& j) -> std::string {
        try {
            resultsFromJson(j);
        } catch (const FormatError& e) {
            return e.what();
        }
        FAIL("resultsFromJson accepted a malformed document");
        return {};
    };

    const std::string cellKey = messageOf(withCell(good, 1, withoutKey(good["cells"][1], "ms_p90")));
    CHECK(cellKey == "results.json: cells[1].ms_p90: missing");
    CHECK(messageOf(withoutKey(good, "metrics")) == "results.json: metrics: missing");
    CHECK(messageOf(withKey(good, "machine", withoutKey(good["machine"], "gl_version"))) ==
          "results.json: machine.gl_version: missing");
    CHECK_THAT(messageOf(withCell(good, 0, withKey(good["cells"][0], "skip", "yes"))),
               Catch::Contains("cells[0].skip") && Catch::Contains("true or false"));
    CHECK_THAT(messageOf(withCell(good, 2, withKey(good["cells"][2], "frames", 2.5))),
               Catch::Contains("cells[2].frames") && Catch::Contains("integer"));
    CHECK_THAT(messageOf(Json::array()), Catch::Contains("must be a JSON object"));
}

TEST_CASE("bench Markdown report states the machine and formats each cell", "[bench]") {
    const Results r = makeResults();
    const std::string md = markdownReport(r);
    const std::vector<std::string> ls = lines(md);
    REQUIRE(!ls.empty());
    CHECK(ls[0] == "# boldcast bench");
    CHECK_THAT(md, Catch::Contains("\n**Machine:** Intel(R) Xeon(R) Gold 6338 CPU @ 2.00GHz, 16 cores, "
                                   "GL NVIDIA H100 PCIe/PCIe/SSE2 (4.6.0 NVIDIA 535.104.05), "
                                   "2025-03-01T12:00:00Z, boldcast 0.5.0, suite quick\n"));
    // 1000 / 12.34 = 81.04; 11.96 and 13.04 to one decimal; 31.49%; 3.104 and 4.196 to two.
    CHECK_THAT(md, Catch::Contains("\n| mip | cpu | on | on | on | 81.0 | 12.3 (12.0–13.0) | 45.3 | 31.5% | 100.0% | 3.10× | "
                                   "4.20× | — | 2 |\n"));
    CHECK_THAT(md, Catch::Contains("\n| scene | backend | skip | ERT | reuse | fps (median) | ms/frame median (p10–p90) | "
                                   "samples/ray | visible bricks | pixels drawn | speed-up | sample reduction | ideal (reuse) | "
                                   "max \\|Δ\\| |\n"));
    CHECK_THAT(md, Catch::Contains("\n| still | cpu | on | on | off | 25.0 |"));
    CHECK_THAT(md, Catch::Contains("\n| still | cpu | on | on | on | 250.0 | 4.0 (3.8–4.4) | 25.0 | 31.5% | 12.5% | 1.70× | 2.25× | "
                                   "12.50× | 1 |\n"));
    CHECK_THAT(md, Catch::Contains("\n## colin27\n\n512×384 pixels, 60 timed frames per cell.\n"));

    // Datasets in order of first appearance, cells in the order given.
    const size_t colin = md.find("## colin27"), synthetic = md.find("## synthetic 4d");
    const size_t mipRow = md.find("| mip | cpu | on | on"), dvrRow = md.find("| dvr | gl | on | on");
    const size_t baseline = md.find("| mip | cpu | off | off");
    REQUIRE(synthetic != std::string::npos);
    CHECK(colin < mipRow);
    CHECK(mipRow < baseline);
    CHECK(baseline < dvrRow);
    CHECK(dvrRow < synthetic);

    // 412.345 / 380.1 = 1.0848; a metric without a reference has no ratio.
    CHECK_THAT(md, Catch::Contains("\n| `nifti_read_throughput`: readNifti of colin27 func.nii.gz | 412.3 MB/s | "
                                   "380.1 MB/s (zlib gunzip of the same file) | 1.08× |\n"));
    CHECK_THAT(md, Catch::Contains("\n| `prep_time`: boldcast prep of colin27 | 1.500 s | — | — |\n"));
    CHECK(md.find("## Measurements") > synthetic);
    CHECK_THAT(md, Catch::EndsWith("## Notes\n\n- gl backend skipped for synthetic 4d: --quick\n"
                                   "- peers missing: vtk\n"));

    Results noGl = r;
    noGl.machine.glRenderer.clear();
    noGl.machine.glVersion.clear();
    CHECK_THAT(markdownReport(noGl), Catch::Contains("@ 2.00GHz, 16 cores, no GL, 2025-03-01T12:00:00Z"));
}

TEST_CASE("bench CSV repeats the machine on every row and quotes fields", "[bench]") {
    Results r = makeResults();
    r.machine.cpu = "Acme \"Turbo\", 8-core";
    const std::string dir = test::scratchDir("bench-csv");
    writeReport(r, dir);
    const std::vector<std::string> rows = lines(readText(dir + "/results.csv"));
    REQUIRE(rows.size() == r.cells.size() + 1);
    CHECK(rows[0] ==
          "cpu,cores,gl_renderer,gl_version,date,version,suite,dataset,scene,backend,skip,ert,width,height,frames,"
          "ms_median,ms_min,ms_max,ms_p10,ms_p90,fps_median,samples_per_ray,visible_brick_fraction,speedup,"
          "sample_reduction,max_abs_diff,mean_abs_diff,reuse,pixels_redrawn_fraction,ideal_speedup");
    const std::string machine = "\"Acme \"\"Turbo\"\", 8-core\",16,NVIDIA H100 PCIe/PCIe/SSE2,4.6.0 NVIDIA 535.104.05,"
                                "2025-03-01T12:00:00Z,0.5.0,quick,";
    for (size_t i = 1; i < rows.size(); ++i) CHECK_THAT(rows[i], Catch::StartsWith(machine));
    CHECK(rows[1] == machine + "colin27,mip,cpu,true,true,512,384,60,12.34,0.30000000000000004,16.042,11.96,13.04," +
                         "81.03727714748784,45.27,0.3149,3.104,4.196,2,0.0123,true,1,0");
    CHECK_THAT(rows.back(), Catch::EndsWith(",true,0.125,12.5"));
    CHECK_THAT(rows[6], Catch::StartsWith(machine + "synthetic 4d,dvr,cpu,true,true,"));
}

TEST_CASE("bench writeReport writes the JSON, CSV, Markdown and charts", "[bench]") {
    const Results r = makeResults();
    const std::string dir = test::scratchDir("bench-report") + "/new/report";  // created on the way
    const std::vector<std::string> written = writeReport(r, dir);
    const std::vector<std::string> expected{"results.json", "results.csv", "results.md",
                                            "fps_colin27.png", "samples_colin27.png",
                                            "fps_synthetic_4d.png", "samples_synthetic_4d.png",
                                            "fps_played.png", "samples_played.png"};
    REQUIRE(written.size() == expected.size());
    for (size_t i = 0; i < expected.size(); ++i) CHECK(written[i] == dir + "/" + expected[i]);
    std::vector<std::string> sorted = expected;
    std::sort(sorted.begin(), sorted.end());
    CHECK(filesIn(dir) == sorted);  // and no temporaries left behind

    checkSameResults(r, resultsFromJson(Json::parse(readText(dir + "/results.json"), "results.json")));
    CHECK(readText(dir + "/results.md") == markdownReport(r));

    checkColinFpsChart(readImage(dir + "/fps_colin27.png"), r);
    for (const char* name : {"samples_colin27.png", "fps_synthetic_4d.png", "samples_synthetic_4d.png"}) {
        INFO(name);
        const Image img = readImage(dir + "/" + name);
        CHECK(img.width == 1000);
        CHECK(img.height == 560);
        CHECK(img.nonWhite(0, img.height) > 5000);
    }
    // samples_synthetic_4d: one group centred at 530, bars 80 wide; 12.5 against 25 samples per ray.
    const Image samples = readImage(dir + "/samples_synthetic_4d.png");
    CHECK(samples.at(530 - 44, kAxisRow - 3) == kSkipOnColour);
    CHECK(samples.at(530 + 44, kAxisRow - 3) == kSkipOffColour);
    const int hOn = samples.barHeight(530 - 44, kSkipOnColour), hOff = samples.barHeight(530 + 44, kSkipOffColour);
    CHECK(std::abs(2 * hOn - hOff) <= 2);
}

TEST_CASE("bench charts keep their labels with the built-in font", "[bench]") {
    const ScopedEnv noFont("BOLDCAST_CHART_FONT", "/nonexistent/boldcast-no-such-font.ttf");
    const Results r = makeResults();
    const std::string dir = test::scratchDir("bench-bitmap-font");
    writeReport(r, dir);
    const Image img = readImage(dir + "/fps_colin27.png");
    checkColinFpsChart(img, r);
    // The bitmap font draws whole pixels in the ink colour.
    size_t ink = 0;
    for (int y = 0; y < 60; ++y)
        for (int x = 0; x < img.width; ++x) ink += img.at(x, y) == Rgb{20, 20, 20};
    CHECK(ink > 300);
}

TEST_CASE("bench chart file names are sanitized dataset names", "[bench]") {
    Results r = makeResults();
    for (Cell& c : r.cells) c.dataset = c.dataset == "colin27" ? "sub-01/func run" : "sub-01 func/run";
    const std::string dir = test::scratchDir("bench-sanitize");
    const std::vector<std::string> written = writeReport(r, dir);
    // Both names sanitize to sub-01_func_run: the second dataset is numbered.
    CHECK(filesIn(dir) == std::vector<std::string>{"fps_sub-01_func_run.png", "fps_sub-01_func_run_2.png",
                                                   "results.csv", "results.json", "results.md",
                                                   "samples_sub-01_func_run.png", "samples_sub-01_func_run_2.png"});
    CHECK(written.size() == 7);
    CHECK(readImage(dir + "/fps_sub-01_func_run.png").width == 1000);
}

TEST_CASE("bench chart of a dataset without ERT-on cells says so", "[bench]") {
    Results r = makeResults();
    r.cells = {makeCell("baseline only", "mip", "cpu", false, false, 30.0, 200.0)};
    const std::string dir = test::scratchDir("bench-no-ert");
    CHECK(writeReport(r, dir).size() == 5);
    const Image img = readImage(dir + "/fps_baseline_only.png");
    size_t bars = 0;
    for (int y = 100; y < kAxisRow; ++y)
        for (int x = 0; x < img.width; ++x) bars += img.at(x, y) == kSkipOnColour || img.at(x, y) == kSkipOffColour;
    CHECK(bars == 0);
    CHECK(img.nonWhite(270, 295) > 100);  // the message across the middle of the plot
}

TEST_CASE("bench writeReport under a regular file fails and leaves nothing", "[bench]") {
    const std::string dir = test::scratchDir("bench-not-a-dir");
    const std::string file = dir + "/plain";
    std::ofstream(file) << "not a directory\n";
    const std::string target = file + "/report";
    CHECK_THROWS_WITH(writeReport(makeResults(), target), Catch::StartsWith(target + ": "));
    CHECK_THROWS_AS(writeReport(makeResults(), target), IoError);
    CHECK(filesIn(dir) == std::vector<std::string>{"plain"});
    CHECK(readText(file) == "not a directory\n");

    // DIR itself a regular file.
    CHECK_THROWS_AS(writeReport(makeResults(), file), IoError);
    CHECK(readText(file) == "not a directory\n");
}

TEST_CASE("bench writeReport failing part way renames nothing", "[bench]") {
    const std::string dir = test::scratchDir("bench-part-way");
    // A directory where results.csv goes fails the report once every temporary is
    // complete (results.json's first): nothing is renamed and no temporary is left.
    const std::string blocker = dir + "/results.csv";
    fs::create_directory(blocker);
    fs::create_directory(blocker + "/keep");
    CHECK_THROWS_WITH(writeReport(makeResults(), dir), Catch::StartsWith(dir + "/results.csv: "));
    CHECK(filesIn(dir) == std::vector<std::string>{"results.csv"});
    CHECK(fs::is_directory(blocker + "/keep"));
}
