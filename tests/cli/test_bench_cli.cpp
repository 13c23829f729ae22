// boldcast bench, run as a user would: the quick suite on the CPU backend, tiny
// frames, and its outputs checked for the values the suite promises.

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <string>
#include <vector>

#include "boldcast/json.h"
#include "run_command.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

using Outcome = test::CommandResult;

Outcome runBench(std::vector<std::string> args, const std::string& scratch) {
    args.insert(args.begin(), "bench");
    return test::runCommand(BOLDCAST_EXE, args, scratch);
}

std::string slurp(const std::string& path) {
    std::ifstream in(path);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

}  // namespace

TEST_CASE("cli: bench --quick measures every cell against its baseline and writes the report", "[cli][bench]") {
    const std::string dir = test::scratchDir("bench_quick");
    const std::string out = dir + "/out";
    const Outcome r = runBench({"--quick", "--out", out, "--size", "48", "--frames", "3", "--backends", "cpu"}, dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Json j = Json::parse(slurp(out + "/results.json"), "results.json");
    CHECK(j["machine"]["suite"].asString() == "quick");
    CHECK(j["machine"]["cores"].asInt() >= 1);
    // Two datasets, six scenes each, every scene in four configurations.
    const Json& cells = j["cells"];
    REQUIRE(cells.size() == 2 * 6 * 4);
    int stillCells = 0;
    std::set<std::string> datasets;
    for (const Json& c : cells.items()) {
        datasets.insert(c["dataset"].asString());
        INFO(c["dataset"].asString() << " / " << c["scene"].asString() << " skip " << c["skip"].asBool() << " ert " << c["ert"].asBool());
        CHECK(c["backend"].asString() == "cpu");
        CHECK(c["frames"].asInt() == 3);
        CHECK(c["width"].asInt() == 48);
        CHECK(c["fps_median"].asNumber() > 0);
        CHECK(c["ms_min"].asNumber() <= c["ms_median"].asNumber());
        CHECK(c["ms_median"].asNumber() <= c["ms_max"].asNumber());
        CHECK(c["samples_per_ray"].asNumber() > 0);
        const bool skip = c["skip"].asBool(), ert = c["ert"].asBool(), reuse = c["reuse"].asBool();
        if (c["scene"].asString().rfind("playing, camera still", 0) == 0) {  // mono, and the stereo pair
            // Reuse × skipping, ERT on; the baseline both off. Reuse changes no pixel, draws
            // fewer, and its ideal is measured.
            ++stillCells;
            CHECK(ert);
            if (!skip && !reuse) CHECK(c["speedup"].asNumber() == Approx(1.0));
            CHECK(c["max_abs_diff"].asInt() == 0);
            if (reuse) {
                CHECK(c["pixels_redrawn_fraction"].asNumber() < 1.0);
                CHECK(c["ideal_speedup"].asNumber() > 1.0);
            } else {
                CHECK(c["pixels_redrawn_fraction"].asNumber() == 1.0);
            }
            continue;
        }
        CHECK(reuse);
        if (!skip && !ert) {
            // The baseline itself.
            CHECK(c["speedup"].asNumber() == Approx(1.0));
            CHECK(c["sample_reduction"].asNumber() == Approx(1.0));
            CHECK(c["max_abs_diff"].asInt() == 0);
        }
        // Skipping alone changes no pixel and never adds samples.
        if (skip && !ert) {
            CHECK(c["max_abs_diff"].asInt() == 0);
            CHECK(c["sample_reduction"].asNumber() >= 1.0);
        }
    }
    CHECK(datasets == std::set<std::string>{"seed", "colin27"});
    CHECK(stillCells == 2 * 2 * 4);
    std::set<std::string> notes;
    for (const Json& n : j["notes"].items()) notes.insert(n.asString());
    CHECK(notes.count("frames per cell: 3 (the record uses at least 30)") == 1);
    CHECK(notes.count("quick suite: the HCP-scale dataset is left out, and GL's samples per ray and visible bricks come from every 6th "
                      "view and the last") == 1);
    std::set<std::string> metrics;
    for (const Json& m : j["metrics"].items()) {
        metrics.insert(m["name"].asString());
        CHECK(m["value"].asNumber() > 0);
    }
    for (const char* name : {"nifti_read_seed", "prep_time_seed", "prep_peak_memory_seed", "open_to_first_frame_cpu_seed",
                             "peak_memory_cpu_colin27", "reuse_speedup_cpu_seed_skip", "reuse_speedup_cpu_colin27_noskip",
                             "reuse_speedup_cpu_seed_sbs_skip"})
        CHECK(metrics.count(name) == 1);
    // The report: the table on stdout and in results.md, the CSV, the charts.
    CHECK(r.out.find("colin27") != std::string::npos);
    CHECK(slurp(out + "/results.md").find("| translucent") != std::string::npos);
    const std::string csv = slurp(out + "/results.csv");
    CHECK(std::count(csv.begin(), csv.end(), '\n') >= 49);  // the header and a row per cell
    for (const char* chart : {"fps_seed.png", "samples_colin27.png"}) {
        auto in = OIIO::ImageInput::open(out + "/" + chart);
        REQUIRE(in);
        CHECK(in->spec().width > 400);
    }
}

TEST_CASE("cli: bench refuses bad flags by name", "[cli][bench]") {
    const std::string dir = test::scratchDir("bench_flags");
    Outcome r = runBench({"--out", dir + "/o", "--backends", "cpu,vulkan"}, dir);
    CHECK(r.code != 0);
    CHECK(r.err.find("--backends = vulkan") != std::string::npos);
    r = runBench({"--out", dir + "/o", "--size", "8"}, dir);
    CHECK(r.code != 0);
    CHECK(r.err.find("--size = 8") != std::string::npos);
    r = runBench({"--out", dir + "/o", "--frames", "0"}, dir);
    CHECK(r.code != 0);
    CHECK(r.err.find("--frames = 0") != std::string::npos);
    // Nothing was measured, so nothing was written.
    CHECK(!std::filesystem::exists(dir + "/o/results.json"));
}
