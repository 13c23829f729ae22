// Sequences: the frame rule, the statistics and their JSON file.
#include <catch2/catch.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "boldcast/json.h"
#include "boldcast/sequence.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

Json readJson(const std::string& path) {
    std::ifstream in(path);
    return Json::parse(std::string(std::istreambuf_iterator<char>(in), {}), path);
}

std::vector<std::string> namesIn(const std::string& dir) {
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(dir)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

SequenceStats threeFrames() {
    SequenceStats st;
    RenderStats a;
    a.rays = 100;
    a.samples = 1000;
    a.zeroOpacitySamples = 250;
    a.bricksVisibleFraction = 0.5;
    a.milliseconds = 8.0;
    RenderStats b = a;
    b.rays = 50;
    b.samples = 700;
    b.zeroOpacitySamples = 50;
    b.bricksVisibleFraction = 0.25;
    b.milliseconds = 2.0;
    a.pixelsRedrawn = 64 * 48;
    a.unavoidableSamples = 1000;
    b.pixelsRedrawn = 300;
    b.reused = true;
    b.unavoidableSamples = 120;
    RenderStats c = a;
    c.milliseconds = 4.0;
    c.bricksVisibleFraction = 0.75;
    c.pixelsRedrawn = 0;
    c.reused = true;
    c.unavoidableSamples = 0;
    for (const RenderStats& f : {a, b, c}) st.add(f);
    return st;
}

}  // namespace

TEST_CASE("sequence: frames orbit over the sequence and the time wraps around the run", "[sequence]") {
    CHECK(sequenceAzimuth(10.0, 0, 4, 360.0) == 10.0);
    CHECK(sequenceAzimuth(10.0, 3, 4, 360.0) == 280.0);
    CHECK(sequenceAzimuth(10.0, 0, 1, 360.0) == 10.0);  // one frame does not orbit
    CHECK(sequenceTime(2, 0, 3, 5) == 2);
    CHECK(sequenceTime(2, 1, 3, 5) == 0);
    CHECK(sequenceTime(2, 4, 3, 5) == 4);
    CHECK(sequenceTime(2, 4, 0, 5) == 2);
}

TEST_CASE("sequence: writeStatsJson writes the statistics and the extra members, and no temporary", "[sequence]") {
    const std::string dir = test::scratchDir("sequence-stats");
    const std::string path = dir + "/stats.json";
    Json extra = Json::object();
    extra.set("renderer", "test");
    writeStatsJson(path, threeFrames(), 64, 48, true, false, extra);
    CHECK(namesIn(dir) == std::vector<std::string>{"stats.json"});

    const Json j = readJson(path);
    CHECK(j["frames"].asInt() == 3);
    CHECK(j["width"].asInt() == 64);
    CHECK(j["height"].asInt() == 48);
    CHECK(j["ms_per_frame"]["min"].asNumber() == 2.0);
    CHECK(j["ms_per_frame"]["median"].asNumber() == 4.0);
    CHECK(j["ms_per_frame"]["max"].asNumber() == 8.0);
    CHECK(j["fps_median"].asNumber() == 250.0);
    CHECK(j["rays"].asInt() == 250);
    CHECK(j["samples_total"].asInt() == 2700);
    CHECK(j["samples_per_ray_mean"].asNumber() == Approx(10.8));
    CHECK(j["bricks_visible_fraction"].asNumber() == Approx(0.5));
    CHECK(j["zero_opacity_samples"].asInt() == 550);
    CHECK(j["skip"].asBool());
    CHECK_FALSE(j["ert"].asBool());
    CHECK(j["renderer"].asString() == "test");
    CHECK(j["pixels_redrawn_fraction"].asNumber() == Approx((64.0 * 48.0 + 300.0) / (3.0 * 64.0 * 48.0)));
    CHECK(j["reused_frames"].asInt() == 2);
    CHECK(j["samples_unavoidable"].asInt() == 1120);

    // No frames: zeros, not a division by zero.
    writeStatsJson(path, SequenceStats{}, 8, 8, false, true);
    const Json empty = readJson(path);
    CHECK(empty["frames"].asInt() == 0);
    CHECK(empty["fps_median"].asNumber() == 0.0);
    CHECK(empty["samples_per_ray_mean"].asNumber() == 0.0);
    CHECK(empty["bricks_visible_fraction"].asNumber() == 0.0);
    CHECK(empty["pixels_redrawn_fraction"].asNumber() == 0.0);
    CHECK_FALSE(empty.has("renderer"));
}

TEST_CASE("sequence: concurrent writers of one folder and one file all succeed", "[sequence]") {
    const std::string dir = test::scratchDir("sequence-stats-concurrent");
    const SequenceStats st = threeFrames();
    constexpr int kWriters = 8, kRounds = 20;
    std::vector<std::thread> writers;
    std::vector<int> failures(kWriters, 0);
    for (int w = 0; w < kWriters; ++w)
        writers.emplace_back([&, w] {
            for (int r = 0; r < kRounds; ++r) {
                try {
                    // Half the writers share one file, the others have one each.
                    const std::string name = w % 2 ? "shared.json" : "own_" + std::to_string(w) + ".json";
                    Json extra = Json::object();
                    extra.set("writer", w);
                    writeStatsJson(dir + "/" + name, st, 16 + w, 16, true, true, extra);
                } catch (...) {
                    ++failures[static_cast<size_t>(w)];
                }
            }
        });
    for (std::thread& t : writers) t.join();
    CHECK(failures == std::vector<int>(kWriters, 0));
    CHECK(namesIn(dir) == std::vector<std::string>{"own_0.json", "own_2.json", "own_4.json", "own_6.json", "shared.json"});
    // The shared file is one writer's whole file.
    const Json shared = readJson(dir + "/shared.json");
    const int64_t w = shared["writer"].asInt();
    CHECK(w % 2 == 1);
    CHECK(shared["width"].asInt() == 16 + w);
    CHECK(readJson(dir + "/own_4.json")["width"].asInt() == 20);
}
