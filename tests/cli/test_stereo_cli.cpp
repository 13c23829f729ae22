// `boldcast render --stereo`: the frame's layout in the written bytes, sequences and
// contact sheets of stereo frames, their statistics, and the flags' errors.
#include <catch2/catch.hpp>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "run_command.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

using Result = test::CommandResult;

Result run(const std::vector<std::string>& args, const std::string& scratch) { return test::runCommand(BOLDCAST_EXE, args, scratch); }

// A textured block with activity: a scene with depth, so the eyes differ.
void writeScene(const std::string& path) {
    Grid g;
    g.dims = {24, 20, 16};
    g.indexToWorld = {{{2, 0, 0, -24}, {0, 2, 0, -18}, {0, 0, 2, -14}, {0, 0, 0, 1}}};
    FloatVolume s(g);
    for (int k = 2; k < 14; ++k)
        for (int j = 3; j < 17; ++j)
            for (int i = 4; i < 20; ++i) s.at(i, j, k) = static_cast<float>(40 + (i * 7 + j * 3 + k * 5) % 200);
    BcvWriteOptions o;
    o.brickSize = 8;
    BcvWriter w(path, o);
    w.setStructural(s);
    w.beginActivity(g, 2, 2.0);
    for (int t = 0; t < 2; ++t) {
        FloatVolume a(g);
        for (int k = 6; k < 10; ++k)
            for (int j = 8; j < 12; ++j) a.at(10 + 3 * t, j, k) = 5.0f;
        w.addStep(a.voxels.data(), 2.0 * t);
    }
    w.finish(Json::object());
}

std::string readBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

// Columns [x0, x0 + w) of every row of an image `width` pixels wide.
std::string columns(const std::string& rgba, int width, int x0, int w) {
    std::string out;
    const size_t row = static_cast<size_t>(width) * 4;
    for (size_t at = 0; at + row <= rgba.size(); at += row) out += rgba.substr(at + static_cast<size_t>(x0) * 4, static_cast<size_t>(w) * 4);
    return out;
}

}  // namespace

TEST_CASE("cli: render --stereo writes the pair in its layout, in sequences, sheets and statistics", "[cli][render][stereo]") {
    const std::string dir = test::scratchDir("cli-stereo");
    const std::string bcv = dir + "/scene.bcv";
    writeScene(bcv);
    const std::vector<std::string> view = {"--azimuth", "-40", "--elevation", "20", "--opacity", "skin"};
    auto render = [&](std::vector<std::string> args) {
        std::vector<std::string> all = {"render", bcv};
        all.insert(all.end(), view.begin(), view.end());
        all.insert(all.end(), args.begin(), args.end());
        const Result r = run(all, dir);
        INFO(r.err);
        REQUIRE(r.code == 0);
    };
    // Zero separation: both halves are the mono image at the eye's size (half the width).
    render({"-o", dir + "/mono.rgba", "--size", "32x40"});
    render({"-o", dir + "/zero.rgba", "--size", "64x40", "--stereo", "sbs", "--eye-separation", "0"});
    const std::string mono = readBytes(dir + "/mono.rgba"), zero = readBytes(dir + "/zero.rgba");
    REQUIRE(zero.size() == 64u * 40u * 4u);
    CHECK(columns(zero, 64, 0, 32) == mono);
    CHECK(columns(zero, 64, 32, 32) == mono);
    // The default separation: the eyes differ from each other and from the middle.
    render({"-o", dir + "/pair.rgba", "--size", "64x40", "--stereo", "sbs"});
    const std::string pair = readBytes(dir + "/pair.rgba");
    CHECK(columns(pair, 64, 0, 32) != columns(pair, 64, 32, 32));
    CHECK(columns(pair, 64, 0, 32) != mono);
    // Top-bottom with zero separation: the mono image at half the height, twice.
    render({"-o", dir + "/tbmono.rgba", "--size", "32x20"});
    render({"-o", dir + "/tb.rgba", "--size", "32x40", "--stereo", "top-bottom", "--eye-separation", "0"});
    CHECK(readBytes(dir + "/tb.rgba") == readBytes(dir + "/tbmono.rgba") + readBytes(dir + "/tbmono.rgba"));

    // A sequence and a contact sheet of anaglyph frames, timed whole.
    render({"-o", dir + "/seq_%02d.png", "--size", "24x24", "--stereo", "anaglyph", "--frames", "3", "--orbit", "30",
            "--time-step", "1", "--stats-json", dir + "/seq.json"});
    for (const char* f : {"/seq_00.png", "/seq_01.png", "/seq_02.png"}) CHECK(std::filesystem::exists(dir + f));
    std::ifstream sj(dir + "/seq.json");
    const Json stats = Json::parse(std::string(std::istreambuf_iterator<char>(sj), {}));
    CHECK(stats["frames"].asInt() == 3);
    CHECK(stats["width"].asInt() == 24);
    CHECK(stats["height"].asInt() == 24);
    CHECK(stats["stereo"].asString() == "anaglyph");
    CHECK(stats["eye_separation_mm"].asNumber() == 64.0);
    CHECK(stats["ms_per_frame"]["min"].asNumber() > 0.0);
    // Both eyes' rays: with zero separation, exactly twice a mono frame's at the same size
    // when every frame is drawn whole; reusing, the second eye is the first one's view, a copy.
    render({"-o", dir + "/m.png", "--size", "24x24", "--stats-json", dir + "/m.json"});
    render({"-o", dir + "/a.png", "--size", "24x24", "--stereo", "anaglyph", "--eye-separation", "0", "--no-reuse", "--stats-json",
            dir + "/a.json"});
    render({"-o", dir + "/r.png", "--size", "24x24", "--stereo", "anaglyph", "--eye-separation", "0", "--stats-json", dir + "/r.json"});
    auto readJson = [](const std::string& path) {
        std::ifstream in(path);
        return Json::parse(std::string(std::istreambuf_iterator<char>(in), {}), path);
    };
    const Json monoStats = readJson(dir + "/m.json"), anaStats = readJson(dir + "/a.json");
    CHECK(monoStats["rays"].asNumber() > 0.0);
    CHECK(anaStats["rays"].asNumber() == 2.0 * monoStats["rays"].asNumber());
    CHECK(anaStats["samples_total"].asNumber() == 2.0 * monoStats["samples_total"].asNumber());
    const Json reuseStats = readJson(dir + "/r.json");
    CHECK(reuseStats["rays"].asNumber() == monoStats["rays"].asNumber());
    CHECK(reuseStats["pixels_redrawn_fraction"].asNumber() == 0.5);
    CHECK(readBytes(dir + "/r.png") == readBytes(dir + "/a.png"));
    render({"-o", dir + "/sheet.rgba", "--size", "16x8", "--stereo", "sbs", "--frames", "2", "--time-step", "1", "--contact-sheet"});
    CHECK(readBytes(dir + "/sheet.rgba").size() == 32u * 8u * 4u);
}

TEST_CASE("cli: bad --stereo and --eye-separation values name the flag and the value", "[cli][render][stereo]") {
    const std::string dir = test::scratchDir("cli-stereo-errors");
    const std::string bcv = dir + "/scene.bcv";
    writeScene(bcv);
    for (const auto& bad : std::vector<std::pair<std::vector<std::string>, std::string>>{
             {{"--stereo", "sideways"}, "--stereo = sideways: expected off, sbs, top-bottom or anaglyph"},
             {{"--stereo", "sbs", "--eye-separation", "-5"}, "--eye-separation = -5: must be 0..200 mm"},
             {{"--stereo", "anaglyph", "--eye-separation", "250"}, "--eye-separation = 250: must be 0..200 mm"},
             {{"--stereo", "sbs", "--size", "63x40"}, "--size = 63x40: side-by-side stereo halves it: needs an even width"},
             {{"--stereo", "top-bottom", "--size", "64x41"}, "--size = 64x41: top-bottom stereo halves it: needs an even height"},
             {{"--stereo", "anaglyph", "--ortho"},
              "--stereo = anaglyph: needs the perspective camera (orthographic projection has no parallax)"}}) {
        std::vector<std::string> args = {"render", bcv, "-o", dir + "/bad.png"};
        args.insert(args.end(), bad.first.begin(), bad.first.end());
        const Result r = run(args, dir);
        CHECK(r.code == 1);
        CHECK(r.err == "boldcast: error: " + bad.second + "\n");
    }
    CHECK_FALSE(std::filesystem::exists(dir + "/bad.png"));
}
