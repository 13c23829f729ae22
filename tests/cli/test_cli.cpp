// The boldcast command line, run as a user would: exit codes, one-line errors, JSON output.

#include <OpenImageIO/imageio.h>

#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "boldcast/annotation.h"
#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/vdb_io.h"
#include "boldcast/view.h"
#include "run_command.h"
#include "test_paths.h"
#include "verify_output.h"

using namespace boldcast;

namespace {

using Result = test::CommandResult;

Result run(const std::vector<std::string>& args, const std::string& scratch) { return test::runCommand(BOLDCAST_EXE, args, scratch); }

Grid obliqueGrid(std::array<int64_t, 3> dims, double voxel, double angle) {
    Grid g;
    g.dims = dims;
    const double c = std::cos(angle), s = std::sin(angle);
    g.indexToWorld = {{{voxel * c, -voxel * s, 0, -20}, {voxel * s, voxel * c, 0, -15}, {0, 0, -voxel, 12}, {0, 0, 0, 1}}};
    return g;
}

// A small .bcv and its .vdb twin, with a structural volume and 3 steps of activity.
void writeScene(const std::string& bcvPath, const std::string& vdbPath) {
    FloatVolume s(obliqueGrid({20, 18, 14}, 1.0, 0.1));
    for (int64_t k = 0; k < 14; ++k)
        for (int64_t j = 0; j < 18; ++j)
            for (int64_t i = 0; i < 20; ++i) s.at(i, j, k) = static_cast<float>((i * 7 + j * 3 + k * 5) % 200);
    const Grid fg = obliqueGrid({8, 7, 5}, 2.5, -0.3);
    BcvWriteOptions o;
    o.brickSize = 8;
    BcvWriter w(bcvPath, o);
    w.setStructural(s);
    w.beginActivity(fg, 3, 2.0);
    VdbWriter v(vdbPath, Json::object());
    v.setStructural(s, 0.0f);
    for (int t = 0; t < 3; ++t) {
        FloatVolume a(fg);
        a.at(2 + t, 3, 2) = 4.5f + static_cast<float>(t);
        a.at(5, 1, 3) = -3.25f;
        w.addStep(a.voxels.data(), 2.0 * t);
        v.addActivityStep(t, 2.0 * t, a);
    }
    Json extra = Json::object();
    Json act = Json::object();
    act.set("mode", "test");
    act.set("units", "z");
    act.set("default_threshold", 3.1);
    extra.set("activity", act);
    Json prov = Json::object();
    prov.set("tool", "cli test");
    extra.set("provenance", prov);
    w.finish(extra);
    v.write();
}

}  // namespace

TEST_CASE("cli: --version and --help", "[cli]") {
    const std::string dir = test::scratchDir("cli-version");
    const Result v = run({"--version"}, dir);
    CHECK(v.code == 0);
    CHECK(v.out.find("boldcast ") == 0);
    for (const char* sub : {"info", "verify"}) {
        const Result h = run({sub, "--help"}, dir);
        CHECK(h.code == 0);
        CHECK(h.out.find("--json") != std::string::npos);
    }
    const Result none = run({}, dir);
    CHECK(none.code != 0);
    const Result bad = run({"info", "--no-such-flag", "x"}, dir);
    CHECK(bad.code != 0);
    CHECK(bad.code < 128);
}

TEST_CASE("cli: info --json --stats on ch2 gives the header's facts", "[cli]") {
    const std::string dir = test::scratchDir("cli-info-ch2");
    const Result r = run({"info", "--json", "--stats", test::mricronDir() + "/templates/ch2.nii.gz"}, dir);
    REQUIRE(r.code == 0);
    const Json j = Json::parse(r.out);
    CHECK(j["format"].asString() == "nifti1");
    CHECK(j["dims"] == Json::arrayOf(std::vector<int>{181, 217, 181}));
    CHECK(j["datatype"].asString() == "uint8");
    CHECK(j["sform_code"].asInt() == 4);
    CHECK(j["affine_source"].asString() == "sform");
    CHECK(j["affine"][0] == Json::arrayOf(std::vector<double>{1, 0, 0, -90}));
    CHECK(j["tr_seconds"].isNull());
    CHECK(j["stats"]["nan"].asInt() == 0);
    CHECK(j["stats"]["min"].asNumber() == 0.0);
    CHECK(j["stats"]["max"].asNumber() <= 255.0);
}

TEST_CASE("cli: bad NIfTI input is one line naming the file, exit 1", "[cli]") {
    const std::string dir = test::scratchDir("cli-bad");
    // 1 KiB of noise (as a JavaScript reader's test file has): its first four bytes,
    // the header size, are neither 348 nor 540 in either byte order.
    const std::string notNifti = dir + "/not-nifti.nii";
    {
        std::ofstream out(notNifti, std::ios::binary);
        uint32_t x = 0x2545F491u;
        for (int i = 0; i < 1024; ++i) {
            x = x * 1664525u + 1013904223u;
            out.put(static_cast<char>(x >> 24));
        }
    }
    Result r = run({"info", notNifti}, dir);
    CHECK(r.code == 1);
    CHECK(r.err.find(notNifti) != std::string::npos);
    CHECK(r.err.find("sizeof_hdr") != std::string::npos);
    CHECK(std::count(r.err.begin(), r.err.end(), '\n') == 1);
    r = run({"info", dir + "/missing.nii.gz"}, dir);
    CHECK(r.code == 1);
    CHECK(r.err.find("missing.nii.gz") != std::string::npos);
}

TEST_CASE("cli: info and verify of a .bcv and its .vdb", "[cli][bcv]") {
    const std::string dir = test::scratchDir("cli-bcv");
    const std::string bcvPath = dir + "/scene.bcv", vdbPath = dir + "/scene.vdb";
    writeScene(bcvPath, vdbPath);

    Result r = run({"info", "--json", bcvPath}, dir);
    REQUIRE(r.code == 0);
    const Json j = Json::parse(r.out);
    CHECK(j["format"].asString() == "bcv");
    CHECK(j["version"].asString() == "1.0");
    CHECK(j["structural"]["dims"] == Json::arrayOf(std::vector<int>{20, 18, 14}));
    CHECK(j["structural"]["dtype"].asString() == "uint8");
    CHECK(j["structural"]["brick_size"].asInt() == 8);
    CHECK(j["structural"]["brick_count"].asInt() == 3 * 3 * 2);
    CHECK(j["functional"]["timesteps"].asInt() == 3);
    CHECK(j["functional"]["tr_seconds"].asNumber() == 2.0);
    CHECK(j["activity"]["mode"].asString() == "test");
    CHECK(j["activity"]["default_threshold"].asNumber() == 3.1);
    CHECK(j["activity"]["dtype"].asString() == "int16");
    CHECK(j["provenance"]["tool"].asString() == "cli test");
    CHECK(j["sections"].size() == 1 + 2 + 3 * 2 + 1);

    r = run({"info", "--json", vdbPath}, dir);
    REQUIRE(r.code == 0);
    const Json v = Json::parse(r.out);
    CHECK(v["grids"].size() == 4);

    r = run({"verify", bcvPath, "--against", vdbPath}, dir);
    CHECK(r.code == 0);
    CHECK(r.out.find("ok") != std::string::npos);

    // One flipped byte in the last activity volume: verify fails naming the section.
    {
        const auto f = BcvFile::open(bcvPath);
        uint64_t at = 0;
        for (const auto& e : f->sections())
            if (e.kind == static_cast<uint32_t>(bcv::SectionKind::ActivityVolume) && e.index == 2) at = e.offset;
        REQUIRE(at > 0);
        std::fstream io(bcvPath, std::ios::in | std::ios::out | std::ios::binary);
        io.seekg(static_cast<std::streamoff>(at));
        char c;
        io.get(c);
        io.seekp(static_cast<std::streamoff>(at));
        io.put(static_cast<char>(c ^ 0x40));
    }
    r = run({"verify", bcvPath}, dir);
    CHECK(r.code == 1);
    CHECK(r.err.find("ACTIVITY_VOLUME[2]") != std::string::npos);
    CHECK(r.err.find(bcvPath) != std::string::npos);
}

TEST_CASE("cli: info prints prep's inference legend, and --json its record, only for a file that has one", "[cli][bcv]") {
    const std::string dir = test::scratchDir("cli-info-inference");
    const auto write = [&](const std::string& path, const Json& inference) {
        Grid g;
        g.dims = {6, 5, 4};
        BcvWriter w(path, {});
        w.setStructural(FloatVolume(g, 100.0f));
        w.beginActivity(g, 2, 2.0);
        std::vector<float> a(g.voxelCount(), 0.0f);
        for (int t = 0; t < 2; ++t) w.addStep(a.data(), 2.0 * t);
        Json act = Json::object();
        act.set("units", "z");
        if (!inference.isNull()) act.set("inference", inference);
        Json extra = Json::object();
        extra.set("activity", act);
        w.finish(extra);
    };
    // No legend line: composed from the fields.
    Json record = Json::object();
    record.set("method", "fdr");
    record.set("statistic", "t");
    record.set("df", 113);
    record.set("cut", 3.52);
    record.set("p", 0.00043);
    record.set("q", 0.05);
    record.set("prewhitening", "AR(1)");
    write(dir + "/fdr.bcv", record);
    Result r = run({"info", dir + "/fdr.bcv"}, dir);
    REQUIRE(r.code == 0);
    CHECK(r.out.find("\n  inference     |t|>3.52 p<0.00043 df113, FDR q<0.05, AR(1)\n") != std::string::npos);
    r = run({"info", "--json", dir + "/fdr.bcv"}, dir);
    REQUIRE(r.code == 0);
    CHECK(Json::parse(r.out)["activity"]["inference"] == record);
    // prep's own line, as it is.
    record.set("legend", "|t|>3.52 FDR q<0.05");
    write(dir + "/line.bcv", record);
    r = run({"info", dir + "/line.bcv"}, dir);
    CHECK(r.out.find("\n  inference     |t|>3.52 FDR q<0.05\n") != std::string::npos);
    // A file from before the record: no line, no key.
    write(dir + "/old.bcv", Json());
    r = run({"info", dir + "/old.bcv"}, dir);
    REQUIRE(r.code == 0);
    CHECK(r.out.find("\n  inference") == std::string::npos);
    r = run({"info", "--json", dir + "/old.bcv"}, dir);
    CHECK_FALSE(Json::parse(r.out)["activity"].has("inference"));
}

TEST_CASE("cli: simulate, then prep in events mode writes a .bcv and a .vdb that verify against each other", "[cli][prep]") {
    const std::string dir = test::scratchDir("cli-prep");
    Result r = run({"simulate", "-o", dir + "/sim", "--structural", "analytic"}, dir);
    REQUIRE(r.code == 0);
    const std::string bcvPath = dir + "/run.bcv", vdbPath = dir + "/run.vdb";
    r = run({"prep", "--func", dir + "/sim/func.nii.gz", "--struct", dir + "/sim/struct.nii.gz", "--events", dir + "/sim/events.tsv",
             "-o", bcvPath, "--vdb", vdbPath, "--quiet", "--json"},
            dir);
    REQUIRE(r.code == 0);
    const Json s = Json::parse(r.out);
    CHECK(s["mode"].asString() == "events");
    CHECK(s["units"].asString() == "z");
    CHECK(s["timesteps"].asInt() == 126);
    CHECK(s["significant_voxels"].asInt() > 0);
    CHECK(s["sizes"]["vdb"].asInt() > 0);

    r = run({"verify", bcvPath, "--against", vdbPath, "--json"}, dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Json v = Json::parse(r.out);
    CHECK(v["ok"].asBool());
    CHECK(v["vdb"]["timesteps"].asInt() == 126);
    test::verifyOutput(bcvPath, vdbPath);
    // prep's inference record, as info and the colour bar's legend read it: the default |t| cut, prewhitened.
    r = run({"info", bcvPath}, dir);
    REQUIRE(r.code == 0);
    const size_t line = r.out.find("\n  inference     |t|>3.10 (p<");
    CHECK(line != std::string::npos);
    CHECK(r.out.find(", AR(1)\n", line) != std::string::npos);
    const auto file = BcvFile::open(bcvPath);
    RenderSettings settings;
    const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, settings));
    CHECK(l.bar.inferenceLegend == inferenceLegend(fileInference(*file)));
    CHECK_FALSE(l.bar.inference.empty());
}

TEST_CASE("cli: render writes PNG, EXR, sequences, a contact sheet and stats, and bad flags name themselves", "[cli][render]") {
    const std::string dir = test::scratchDir("cli-render");
    const std::string bcvPath = dir + "/scene.bcv", vdbPath = dir + "/scene.vdb";
    writeScene(bcvPath, vdbPath);
    auto sizeOf = [](const std::string& p, int& w, int& h, std::string& type) {
        auto in = OIIO::ImageInput::open(p);
        if (!in) return false;
        w = in->spec().width;
        h = in->spec().height;
        type = in->spec().format.c_str();
        return true;
    };
    int w = 0, h = 0;
    std::string type;
    Result r = run({"render", bcvPath, "-o", dir + "/one.png", "--size", "64x48", "--time", "1", "--stats-json", dir + "/s.json"}, dir);
    REQUIRE(r.code == 0);
    REQUIRE(sizeOf(dir + "/one.png", w, h, type));
    CHECK(w == 64);
    CHECK(h == 48);
    CHECK(type == "uint8");
    std::ifstream sj(dir + "/s.json");
    const Json stats = Json::parse(std::string(std::istreambuf_iterator<char>(sj), {}));
    for (const char* key : {"frames", "width", "height", "fps_median", "ms_per_frame", "rays", "samples_total",
                            "samples_per_ray_mean", "bricks_visible_fraction", "zero_opacity_samples", "skip", "ert"})
        CHECK(stats.has(key));
    CHECK(stats["width"].asInt() == 64);

    r = run({"render", bcvPath, "-o", dir + "/f.exr", "--size", "32x32"}, dir);
    REQUIRE(r.code == 0);
    REQUIRE(sizeOf(dir + "/f.exr", w, h, type));
    CHECK(type == "float");

    // .rgba: the renderer's premultiplied bytes as they are. The PNG of the same frame
    // holds them un-premultiplied; OpenImageIO reads it back premultiplied, to within a
    // unit of rounding.
    r = run({"render", bcvPath, "-o", dir + "/one.rgba", "--size", "64x48", "--time", "1"}, dir);
    REQUIRE(r.code == 0);
    {
        std::ifstream raw(dir + "/one.rgba", std::ios::binary);
        const std::string bytes(std::istreambuf_iterator<char>(raw), {});
        REQUIRE(bytes.size() == 64u * 48u * 4u);
        auto png = OIIO::ImageInput::open(dir + "/one.png");
        REQUIRE(png);
        std::vector<uint8_t> px(bytes.size());
        REQUIRE(png->read_image(OIIO::TypeDesc::UINT8, px.data()));
        size_t covered = 0, alphaDiffers = 0;
        for (size_t i = 0; i < px.size(); i += 4) {
            const int a = static_cast<uint8_t>(bytes[i + 3]);
            alphaDiffers += a != px[i + 3];
            if (a == 0) continue;
            ++covered;
            for (size_t c = 0; c < 3; ++c)
                CHECK(std::abs(static_cast<int>(px[i + c]) - static_cast<uint8_t>(bytes[i + c])) <= 1);
        }
        CHECK(alphaDiffers == 0);
        CHECK(covered > 0);
    }
    r = run({"render", bcvPath, "-o", dir + "/seq_%03d.png", "--size", "16x16", "--frames", "3", "--orbit", "90", "--time-step", "1"}, dir);
    REQUIRE(r.code == 0);
    for (const char* f : {"/seq_000.png", "/seq_001.png", "/seq_002.png"}) CHECK(sizeOf(dir + f, w, h, type));

    r = run({"render", bcvPath, "-o", dir + "/sheet.png", "--size", "20x10", "--frames", "3", "--time-step", "1", "--contact-sheet"}, dir);
    REQUIRE(r.code == 0);
    REQUIRE(sizeOf(dir + "/sheet.png", w, h, type));
    CHECK(w == 40);  // 2 columns x 20
    CHECK(h == 20);  // 2 rows x 10

    for (const auto& bad : std::vector<std::pair<std::vector<std::string>, std::string>>{
             {{"--size", "0x10"}, "--size"},
             {{"--mode", "xray"}, "--mode"},
             {{"--window", "5"}, "--window"},
             {{"--threshold", "a"}, "--threshold"},
             {{"--opacity", "gauss:0.5"}, "gauss"},
             {{"--lut", "no-such-table"}, "no-such-table"},
             {{"--clip", "0,0,0,1"}, "--clip"},
             {{"--time", "99"}, "--time"},
             {{"--frames", "2"}, "-o"}}) {
        std::vector<std::string> args = {"render", bcvPath, "-o", dir + "/bad.png"};
        args.insert(args.end(), bad.first.begin(), bad.first.end());
        r = run(args, dir);
        INFO(bad.second);
        CHECK(r.code == 1);
        CHECK(r.err.find(bad.second) != std::string::npos);
    }
    CHECK_FALSE(std::ifstream(dir + "/bad.png").good());
}

TEST_CASE("cli: concurrent renders write their images and stats into one folder, one file or their own", "[cli][render]") {
    const std::string dir = test::scratchDir("cli-render-concurrent");
    const std::string scene = dir + "/scene";
    std::filesystem::create_directories(scene);
    const std::string bcvPath = scene + "/scene.bcv";
    writeScene(bcvPath, scene + "/scene.vdb");
    const std::string out = dir + "/out";
    std::filesystem::create_directories(out);
    // Rounds of four renders at once: two onto the same image and statistics file,
    // two onto files of their own; the script's exit names a render that failed.
    const std::string script =
        "for r in 1 2 3 4 5 6; do "
        "\"$0\" render \"$1\" -o \"$2/same.png\" --size 16x16 --stats-json \"$2/same.json\" & a=$!; "
        "\"$0\" render \"$1\" -o \"$2/same.png\" --size 16x16 --stats-json \"$2/same.json\" & b=$!; "
        "\"$0\" render \"$1\" -o \"$2/c.png\" --size 16x16 --frames 2 --time-step 1 --contact-sheet --stats-json \"$2/c.json\" & c=$!; "
        "\"$0\" render \"$1\" -o \"$2/d.png\" --size 24x16 --stats-json \"$2/d.json\" & d=$!; "
        "wait $a || exit 10; wait $b || exit 11; wait $c || exit 12; wait $d || exit 13; "
        "done";
    const Result r = test::runCommand("/bin/sh", {"-c", script, BOLDCAST_EXE, bcvPath, out}, dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    auto readJson = [](const std::string& path) {
        std::ifstream in(path);
        return Json::parse(std::string(std::istreambuf_iterator<char>(in), {}), path);
    };
    const Json same = readJson(out + "/same.json"), c = readJson(out + "/c.json"), d = readJson(out + "/d.json");
    CHECK(same["frames"].asInt() == 1);
    CHECK(same["width"].asInt() == 16);
    CHECK(c["frames"].asInt() == 2);
    CHECK(d["width"].asInt() == 24);
    CHECK(d["height"].asInt() == 16);
    std::vector<std::string> names;
    for (const auto& e : std::filesystem::directory_iterator(out)) names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    // Only the outputs: no temporary left behind.
    CHECK(names == std::vector<std::string>{"c.json", "c.png", "d.json", "d.png", "same.json", "same.png"});
}

TEST_CASE("cli: the render core's settings errors read under the flags' names", "[cli][render]") {
    const std::string dir = test::scratchDir("cli-render-flag-errors");
    const std::string bcvPath = dir + "/scene.bcv";
    writeScene(bcvPath, dir + "/scene.vdb");
    for (const auto& bad : std::vector<std::pair<std::vector<std::string>, std::string>>{
             {{"--step", "0"}, "--step = 0: must be 0.01..16 voxels"},
             {{"--ert", "2"}, "--ert = 2: must be in (0, 1]"},
             {{"--size", "0.5x10"}, "--size = 0.5x10: each side must be 1..16384 pixels"},
             {{"--size", "16384.5x10"}, "--size = 16384.5x10: each side must be 1..16384 pixels"},
             {{"--size", "99999999999x2"}, "--size = 99999999999x2: each side must be 1..16384 pixels"},
             {{"--size", "10.5x10"}, "--size = 10.5x10: needs whole numbers"},
             {{"--window", "5,3"}, "--window = 5,3: needs LO < HI"},
             {{"--activity-opacity", "5"}, "--activity-opacity = 5: must be 0..4"},
             {{"--time", "99"}, "--time = 99: outside 0..2 of " + bcvPath}}) {
        std::vector<std::string> args = {"render", bcvPath, "-o", dir + "/bad.png"};
        args.insert(args.end(), bad.first.begin(), bad.first.end());
        const Result r = run(args, dir);
        CHECK(r.code == 1);
        CHECK(r.err == "boldcast: error: " + bad.second + "\n");
    }
    CHECK_FALSE(std::filesystem::exists(dir + "/bad.png"));
}
