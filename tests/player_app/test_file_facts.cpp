// PlayerState with a real file: the facts the panel needs from it, the scene a dropped
// file gets, and the cut-away plane a frame carries.
#include <catch2/catch.hpp>

#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "app/player_state.h"
#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/volume.h"
#include "state_fixture.h"
#include "test_paths.h"

using namespace boldcast;
using namespace boldcast::app;

namespace {

// 16³ voxels of 1 mm, centred on the world origin.
Grid centredGrid() {
    Grid g;
    g.dims = {16, 16, 16};
    for (int a = 0; a < 3; ++a) g.indexToWorld[a][3] = -7.5;
    return g;
}

// A structural ramp 0..15 along x (or none), and three steps of activity whose
// extremes are +1.5·(t + 1) and −(t + 1), TR 2 s, prep's floor at 0.25.
std::shared_ptr<const BcvFile> writeRun(const std::string& path, bool structural) {
    const Grid g = centredGrid();
    BcvWriter w(path);
    if (structural) {
        FloatVolume v(g);
        for (int64_t k = 0; k < 16; ++k)
            for (int64_t j = 0; j < 16; ++j)
                for (int64_t i = 0; i < 16; ++i) v.at(i, j, k) = static_cast<float>(i);
        w.setStructural(v);
    }
    w.beginActivity(g, 3, 2.0);
    for (int t = 0; t < 3; ++t) {
        std::vector<float> a(g.voxelCount(), 0.0f);
        a[g.index(4, 4, 4)] = 1.5f * static_cast<float>(t + 1);
        a[g.index(10, 10, 10)] = -static_cast<float>(t + 1);
        w.addStep(a.data(), 2.0 * t);
    }
    Json activity = Json::object();
    activity.set("floor_threshold", Json(0.25));
    Json extra = Json::object();
    extra.set("activity", activity);
    w.finish(extra);
    return BcvFile::open(path);
}

double length(const Vec3& v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

}  // namespace

TEST_CASE("file facts: steps, TR, value range, activity maxima, floor, centre and bounding sphere", "[state][file]") {
    const auto file = writeRun(boldcast::test::scratchDir("player_facts") + "/run.bcv", true);
    RenderSettings resolved;
    resolved.windowLo = 2.0;
    resolved.windowHi = 12.0;
    resolved.thresholdPos = resolved.thresholdNeg = 0.5;
    const FileFacts f = factsOf(*file, resolved);
    CHECK(f.steps == 3);
    CHECK(f.hasStructural);
    CHECK(f.trSeconds == 2.0);
    CHECK(f.valueLo == 0.0f);
    CHECK(f.valueHi == 15.0f);
    // 5 % of room above the strongest activity (quantized: within a step's scale).
    CHECK(f.posMax == Approx(4.5 * 1.05).epsilon(1e-3));
    CHECK(f.negMax == Approx(3.0 * 1.05).epsilon(1e-3));
    CHECK(f.floorThreshold == 0.25f);
    CHECK(length(f.centre) == Approx(0.0).margin(1e-12));
    CHECK(f.radius == Approx(8.0 * std::sqrt(3.0)));
    // A current threshold above the data widens the range to it.
    resolved.thresholdPos = 10.0;
    CHECK(factsOf(*file, resolved).posMax == Approx(10.5));
}

TEST_CASE("file facts: the panel's inference legend, in ASCII, only for a file whose prep recorded one", "[state][file]") {
    const std::string dir = boldcast::test::scratchDir("player_facts_inference");
    const auto write = [&](const std::string& path, const Json& inference) {
        const Grid g = centredGrid();
        BcvWriter w(path);
        w.beginActivity(g, 2, 2.0);
        std::vector<float> a(g.voxelCount(), 0.0f);
        for (int t = 0; t < 2; ++t) w.addStep(a.data(), 2.0 * t);
        Json activity = Json::object();
        if (!inference.isNull()) activity.set("inference", inference);
        Json extra = Json::object();
        extra.set("activity", activity);
        w.finish(extra);
        return BcvFile::open(path);
    };
    Json record = Json::object();
    record.set("method", "power");
    record.set("statistic", "chi2");
    record.set("legend", "\xcf\x87\xc2\xb2 > 4.2, p \xe2\x89\xa4 0.001");  // UTF-8 chi squared and "less or equal"
    RenderSettings resolved;
    CHECK(factsOf(*write(dir + "/with.bcv", record), resolved).inference == "chi2 > 4.2, p <= 0.001");
    CHECK(factsOf(*write(dir + "/without.bcv", Json()), resolved).inference.empty());
}

TEST_CASE("file facts: a dropped file gets the scene with its own defaults, at step 0, in a mode it can show", "[state][file]") {
    const std::string dir = boldcast::test::scratchDir("player_drop");
    const auto withStructural = writeRun(dir + "/a.bcv", true);
    const auto activityOnly = writeRun(dir + "/b.bcv", false);
    PlayerState p = boldcast::app::test::midState();
    p.setMode(shared::kModeStructural, 0.0);
    p.editSettings().camera.zoom = 2.0;
    const RenderSettings s = p.sceneFor(*activityOnly);
    CHECK(s.mode == shared::kModeCombined);
    CHECK(s.windowLo == 0.0);
    CHECK(s.windowHi == 0.0);
    CHECK(s.thresholdPos == -1.0);
    CHECK(s.thresholdNeg == -1.0);
    CHECK(s.time == 0);
    CHECK(s.camera.zoom == 2.0);
    CHECK(s.tf.description == p.settings().tf.description);
    CHECK(p.sceneFor(*withStructural).mode == shared::kModeStructural);
    CHECK(modeAvailable(factsOf(*activityOnly, s), shared::kModeActivity));
    CHECK_FALSE(modeAvailable(factsOf(*activityOnly, s), shared::kModeMip));
}

TEST_CASE("file facts: the cut-away plane passes the centre at its depth, facing the viewer as the camera turns", "[state][file]") {
    const auto file = writeRun(boldcast::test::scratchDir("player_cut") + "/run.bcv", true);
    PlayerState p(RenderSettings{}, 0.0, 50.0);
    p.adopt(factsOf(*file, p.settings()), p.settings(), 0.0);
    RenderSettings s = p.frameSettings(*file, 64, 48);
    CHECK(s.width == 64);
    CHECK(s.height == 48);
    CHECK(s.clips.empty());
    p.setCut(true, 0.0);
    p.setCutDepth(3.0, 0.0);
    // The default view: the viewer in front of the face (anterior, +y).
    s = p.frameSettings(*file, 64, 48);
    REQUIRE(s.clips.size() == 1);
    CHECK(s.clips[0].normal[0] == Approx(0.0).margin(1e-9));
    CHECK(s.clips[0].normal[1] == Approx(1.0));
    CHECK(s.clips[0].normal[2] == Approx(0.0).margin(1e-9));
    CHECK(s.clips[0].offset == Approx(3.0));
    // Turned 90° toward the subject's right (+x).
    p.editSettings().camera.azimuthDeg = 90.0;
    s = p.frameSettings(*file, 64, 48);
    REQUIRE(s.clips.size() == 1);
    CHECK(s.clips[0].normal[0] == Approx(1.0));
    CHECK(s.clips[0].normal[1] == Approx(0.0).margin(1e-9));
    CHECK(length(s.clips[0].normal) == Approx(1.0));
    // The state's own settings never hold the plane.
    CHECK(p.settings().clips.empty());
}
