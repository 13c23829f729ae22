// Golden images: ch2 + simulated activity at a few views, against PNGs in tests/data/golden.
// Regenerate after an intended change with BOLDCAST_UPDATE_GOLDEN=1 (and look at them).
#include <OpenImageIO/imageio.h>

#include <catch2/catch.hpp>
#include <cstdlib>
#include <string>
#include <vector>

#include "boldcast/prep.h"
#include "boldcast/raycast.h"
#include "boldcast/simulate.h"
#include "test_paths.h"
#include "verify_output.h"

using namespace boldcast;

namespace {

std::vector<uint8_t> readPng(const std::string& path, int& w, int& h) {
    auto in = OIIO::ImageInput::open(path);
    if (!in) return {};
    const OIIO::ImageSpec& spec = in->spec();
    w = spec.width;
    h = spec.height;
    std::vector<uint8_t> px(static_cast<size_t>(w) * h * 4);
    if (spec.nchannels != 4 || !in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data())) return {};
    in->close();
    return px;
}

void writePng(const std::string& path, const std::vector<uint8_t>& px, int w, int h) {
    auto out = OIIO::ImageOutput::create(path);
    REQUIRE(out);
    REQUIRE(out->open(path, OIIO::ImageSpec(w, h, 4, OIIO::TypeDesc::UINT8)));
    REQUIRE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    out->close();
}

}  // namespace

TEST_CASE("golden images: ch2 with simulated activity at three views", "[render][golden]") {
    const std::string dir = test::scratchDir("golden");
    SimulateOptions so;
    so.seed = 1;
    writeSimulatedRun(simulateRun(so), dir);
    PrepOptions po;
    po.func = dir + "/func.nii.gz";
    po.structural = dir + "/struct.nii.gz";
    po.output = dir + "/run.bcv";
    po.vdb = dir + "/run.vdb";
    po.quiet = true;
    po.progress = false;
    // The renderer is what these pictures pin: the simulator's still run and true headers go in
    // as they are (realignment and coregistration have tests of their own).
    po.realign = false;
    po.coregister = false;
    po.arOrder = 0;  // ... and the white-noise model they were made with (the noise model has tests of its own)
    runPrep(po);
    test::verifyOutput(po.output, po.vdb);
    CpuRenderer r(BcvFile::open(po.output));

    struct View {
        const char* name;
        double azimuth, elevation;
        int mode, blend;
        const char* tf;
        bool clipLeft;
    };
    const View views[] = {
        {"combined_front", 0, 0, shared::kModeCombined, shared::kBlendAdditive, "translucent", false},
        // From the left, the head cut at x = -40 mm: the left motor activation lies on the cut face.
        {"over_cut_left", -90, 10, shared::kModeCombined, shared::kBlendActivityOverAnatomy, "brain", true},
        {"mip_side", 90, 0, shared::kModeMip, shared::kBlendAdditive, "translucent", false},
    };
    const bool update = std::getenv("BOLDCAST_UPDATE_GOLDEN") != nullptr;
    for (const View& v : views) {
        INFO(v.name);
        RenderSettings s;
        s.width = s.height = 160;
        s.time = 17;  // 51 s: inside the block at 30-60 s, past the haemodynamic delay
        s.camera.azimuthDeg = v.azimuth;
        s.camera.elevationDeg = v.elevation;
        s.mode = v.mode;
        s.blend = v.blend;
        s.tf = presetTf(v.tf);
        if (v.clipLeft) s.clips.push_back({{-1, 0, 0}, 40.0});  // keep x >= -40 mm
        std::vector<uint8_t> img(160 * 160 * 4);
        r.render(s, img.data());
        const std::string golden = test::sourceDir() + "/tests/data/golden/" + v.name + ".png";
        if (update) writePng(golden, img, 160, 160);
        int w = 0, h = 0;
        const std::vector<uint8_t> ref = readPng(golden, w, h);
        REQUIRE(w == 160);
        REQUIRE(h == 160);
        REQUIRE(ref.size() == img.size());
        // Tolerance: compilers may contract or reorder float operations differently, so a
        // channel may move by a few levels; structure may not. At most 0.5 % of the channel
        // values may differ by more than 2 levels, none by more than 24.
        size_t off = 0;
        int worst = 0;
        for (size_t i = 0; i < img.size(); ++i) {
            const int d = std::abs(int(img[i]) - int(ref[i]));
            worst = std::max(worst, d);
            off += d > 2;
        }
        CHECK(worst <= 24);
        CHECK(static_cast<double>(off) <= 0.005 * static_cast<double>(img.size()));
        // The scene is not blank: activity colours are present where the view shows them.
        size_t lit = 0;
        for (size_t i = 3; i < img.size(); i += 4) lit += img[i] > 0;
        CHECK(lit > 160 * 160 / 10);
    }
}
