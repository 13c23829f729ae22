// boldcast-player run as a user would, offscreen (CTest runs it under xvfb-run):
// frames, the statistics, and one-line errors that leave no output behind.
#ifdef BOLDCAST_PLAYER_EXE

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <catch2/catch.hpp>
#include <cstdio>
#include <cstdlib>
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

Result player(const std::vector<std::string>& args, const std::string& scratch, const std::string& environment = "") {
    test::requireDisplay();
    return test::runCommand(BOLDCAST_PLAYER_EXE, args, scratch, environment);
}

// A small .bcv: a structural ramp and 4 steps of activity blobs.
void writeScene(const std::string& path) {
    Grid sg;
    sg.dims = {24, 20, 16};
    sg.indexToWorld = {{{1, 0, 0, -12}, {0, 1, 0, -10}, {0, 0, 1, -8}, {0, 0, 0, 1}}};
    FloatVolume s(sg);
    for (int64_t k = 0; k < 16; ++k)
        for (int64_t j = 0; j < 20; ++j)
            for (int64_t i = 0; i < 24; ++i) s.at(i, j, k) = static_cast<float>((i * 7 + j * 3 + k * 5) % 200);
    Grid fg;
    fg.dims = {8, 7, 6};
    fg.indexToWorld = {{{3, 0, 0, -12}, {0, 3, 0, -10}, {0, 0, 3, -8}, {0, 0, 0, 1}}};
    BcvWriteOptions o;
    o.brickSize = 8;
    BcvWriter w(path, o);
    w.setStructural(s);
    w.beginActivity(fg, 4, 2.0);
    for (int t = 0; t < 4; ++t) {
        FloatVolume a(fg);
        a.at(2 + t, 3, 2) = 4.5f + static_cast<float>(t);
        a.at(5, 1, 3) = -3.25f;
        w.addStep(a.voxels.data(), 2.0 * t);
    }
    Json extra = Json::object();
    Json act = Json::object();
    act.set("mode", "test");
    act.set("units", "z");
    act.set("default_threshold", 3.1);
    extra.set("activity", act);
    w.finish(extra);
}

Json readJson(const std::string& path) {
    std::ifstream in(path);
    REQUIRE(in.good());
    return Json::parse(std::string(std::istreambuf_iterator<char>(in), {}), path);
}

struct Image {
    int width = 0, height = 0, channels = 0;
    std::vector<uint8_t> pixels;
};

bool readImage(const std::string& path, Image& image) {
    auto in = OIIO::ImageInput::open(path);
    if (!in) return false;
    image.width = in->spec().width;
    image.height = in->spec().height;
    image.channels = in->spec().nchannels;
    image.pixels.resize(static_cast<size_t>(image.width) * image.height * image.channels);
    return in->read_image(0, 0, 0, image.channels, OIIO::TypeDesc::UINT8, image.pixels.data());
}

}  // namespace

TEST_CASE("player: --offscreen writes the frames and render's statistics plus the GL ones", "[player-cli]") {
    const std::string dir = test::scratchDir("player-offscreen");
    const std::string bcv = dir + "/scene.bcv";
    writeScene(bcv);

    Result r = player({bcv, "--offscreen", "--frames", "3", "--orbit", "90", "--time-step", "1", "--size", "48x32", "--out",
                       dir + "/frames", "--stats-json", dir + "/s.json"},
                      dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    for (const char* name : {"frame_0000.png", "frame_0001.png", "frame_0002.png"}) {
        Image im;
        INFO(name);
        REQUIRE(readImage(dir + "/frames/" + name, im));
        CHECK(im.width == 48);
        CHECK(im.height == 32);
        CHECK(im.channels == 4);
    }
    CHECK_FALSE(std::filesystem::exists(dir + "/frames/frame_0003.png"));

    const Json stats = readJson(dir + "/s.json");
    for (const char* key : {"frames", "width", "height", "fps_median", "ms_per_frame", "rays", "samples_total",
                            "samples_per_ray_mean", "bricks_visible_fraction", "zero_opacity_samples", "skip", "ert",
                            "renderer", "gl_version", "activity_resident", "activity_uploads"})
        CHECK(stats.has(key));
    CHECK(stats["frames"].asInt() == 3);
    CHECK(stats["width"].asInt() == 48);
    CHECK(stats["height"].asInt() == 32);
    for (const char* key : {"min", "median", "max"}) CHECK(stats["ms_per_frame"].has(key));
    CHECK(stats["rays"].asNumber() > 0);
    CHECK(stats["samples_total"].asNumber() > 0);
    CHECK_FALSE(stats["renderer"].asString().empty());
    CHECK_FALSE(stats["gl_version"].asString().empty());
    CHECK(stats["skip"].asBool());
    CHECK(stats["ert"].asBool());
    CHECK(stats["activity_resident"].asBool());  // 4 small steps fit the default budget
    CHECK(stats["activity_uploads"].asInt() == 4);

    r = player({bcv, "--offscreen", "--size", "16x16", "--no-skip", "--no-ert", "--stats-json", dir + "/n.json"}, dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Json noSkip = readJson(dir + "/n.json");
    CHECK(noSkip["frames"].asInt() == 1);
    CHECK_FALSE(noSkip["skip"].asBool());
    CHECK_FALSE(noSkip["ert"].asBool());

    // A budget below one step's activity: the steps stream in as the frames need them.
    r = player({bcv, "--offscreen", "--size", "16x16", "--frames", "4", "--time-step", "1", "--budget-mb", "0.0001",
                "--stats-json", dir + "/streaming.json"},
               dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Json streaming = readJson(dir + "/streaming.json");
    CHECK_FALSE(streaming["activity_resident"].asBool());
    CHECK(streaming["activity_uploads"].asInt() >= 4);
}

TEST_CASE("player: the same scene options give boldcast render's image", "[player-cli]") {
    const std::string dir = test::scratchDir("player-same-image");
    const std::string bcv = dir + "/scene.bcv";
    writeScene(bcv);
    const std::vector<std::vector<std::string>> scenes = {
        {"--size", "64x48", "--time", "2", "--azimuth", "30", "--elevation", "15", "--opacity", "skin", "--lut", "hot"},
        {"--size", "48x48", "--time", "3", "--mode", "activity", "--threshold", "3,3", "--activity-opacity", "2",
         "--pan", "0.1,-0.05", "--zoom", "1.3", "--ortho"},
        // Stereo pairs: both eyes through the same renderer, composed.
        {"--size", "64x48", "--time", "1", "--azimuth", "-40", "--elevation", "20", "--opacity", "skin", "--stereo", "sbs"},
        {"--size", "48x48", "--time", "2", "--stereo", "anaglyph", "--eye-separation", "90", "--zoom", "1.4"}};
    for (size_t k = 0; k < scenes.size(); ++k) {
        const std::vector<std::string>& scene = scenes[k];
        const std::string out = dir + "/" + std::to_string(k);
        std::vector<std::string> gl = {bcv, "--offscreen", "--out", out};
        gl.insert(gl.end(), scene.begin(), scene.end());
        Result r = player(gl, dir);
        INFO(r.err);
        REQUIRE(r.code == 0);
        std::vector<std::string> cpu = {"render", bcv, "-o", out + "/cpu.png"};
        cpu.insert(cpu.end(), scene.begin(), scene.end());
        r = test::runCommand(BOLDCAST_EXE, cpu, dir);
        INFO(r.err);
        REQUIRE(r.code == 0);

        Image a, b;
        REQUIRE(readImage(out + "/frame_0000.png", a));
        REQUIRE(readImage(out + "/cpu.png", b));
        REQUIRE(a.pixels.size() == b.pixels.size());
        // Texture filtering in the GPU's precision moves some samples by a little.
        size_t far = 0, covered = 0;
        double sum = 0;
        for (size_t i = 0; i < a.pixels.size(); ++i) {
            const int d = std::abs(int(a.pixels[i]) - int(b.pixels[i]));
            sum += d;
            if (d > 24) ++far;
            if (i % 4 == 3 && b.pixels[i] > 0) ++covered;
        }
        INFO("scene " << k);
        CHECK(covered > 20);  // something to compare
        CHECK(sum / static_cast<double>(a.pixels.size()) < 2.0);
        CHECK(far <= a.pixels.size() / 100);
    }
}

TEST_CASE("player: bad flags and files are one message naming them, and leave no output", "[player-cli]") {
    const std::string dir = test::scratchDir("player-errors");
    const std::string bcv = dir + "/scene.bcv";
    writeScene(bcv);
    const std::string stats = dir + "/bad.json";
    const std::string missing = dir + "/missing.bcv";
    for (const auto& bad : std::vector<std::pair<std::vector<std::string>, std::string>>{
             {{"--offscreen"}, "--offscreen"},
             {{missing, "--offscreen"}, missing},
             {{bcv, "--offscreen", "--size", "0x10"}, "--size"},
             {{bcv, "--offscreen", "--size", "64"}, "--size"},
             {{bcv, "--offscreen", "--activity-opacity", "5"}, "--activity-opacity"},
             {{bcv, "--offscreen", "--activity-opacity", "-0.5"}, "--activity-opacity"},
             {{bcv, "--offscreen", "--pan", "1"}, "--pan"},
             {{bcv, "--offscreen", "--time", "4"}, "--time"},
             {{bcv, "--offscreen", "--mode", "xray"}, "--mode"},
             {{bcv, "--offscreen", "--budget-mb", "0"}, "--budget-mb"},
             {{bcv, "--offscreen", "--rate", "-1"}, "--rate"},
             {{bcv, "--offscreen", "--frame-budget-ms", "0"}, "--frame-budget-ms"},
             {{bcv, "--offscreen", "--stereo", "cross-eyed"}, "--stereo = cross-eyed"},
             {{bcv, "--offscreen", "--stereo", "sbs", "--eye-separation", "300"}, "--eye-separation = 300"},
             {{bcv, "--offscreen", "--stereo", "sbs", "--size", "33x32"}, "--size = 33x32: side-by-side"},
             {{bcv, "--out", dir + "/frames"}, "--offscreen"}}) {
        std::vector<std::string> args = bad.first;
        // A statistics file where the flag allows one: a failing run must not leave it.
        const bool offscreen = std::find(args.begin(), args.end(), "--offscreen") != args.end();
        if (offscreen) {
            args.push_back("--stats-json");
            args.push_back(stats);
        }
        const Result r = player(args, dir);
        INFO(bad.second);
        INFO(r.err);
        CHECK(r.code != 0);
        CHECK(r.code < 128);  // an error exit, not a crash
        CHECK(r.err.find(bad.second) != std::string::npos);
        CHECK_FALSE(std::filesystem::exists(stats));
    }
    CHECK_FALSE(std::filesystem::exists(dir + "/frames"));
}

TEST_CASE("player: too old an OpenGL is a message saying what the display offers", "[player-cli]") {
    const std::string dir = test::scratchDir("player-old-gl");
    const std::string bcv = dir + "/scene.bcv";
    writeScene(bcv);
    Result r = player({bcv, "--offscreen", "--size", "8x8", "--stats-json", dir + "/s.json"}, dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    // Mesa can be told to offer an older version; other drivers ignore the variable.
    if (readJson(dir + "/s.json")["gl_version"].asString().find("Mesa") == std::string::npos) return;
    r = player({bcv, "--offscreen", "--size", "8x8", "--stats-json", dir + "/old.json"}, dir, "MESA_GL_VERSION_OVERRIDE=3.0");
    CHECK(r.code == 1);
    CHECK(r.err.find("OpenGL 3.3 core is needed") != std::string::npos);
    CHECK(r.err.find("3.0") != std::string::npos);
    CHECK_FALSE(std::filesystem::exists(dir + "/old.json"));
}

#endif  // BOLDCAST_PLAYER_EXE
