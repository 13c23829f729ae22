// The player's first view: for a run with activity, a scene whose first frame shows the
// activity (warm pixels, through the cut-away plane at the strongest step's peak), and
// a window of a useful size whose panel sits beside the volume, not over it.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "app/first_view.h"
#include "app/player_state.h"
#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/raycast.h"
#include "boldcast/volume.h"
#include "test_paths.h"

using namespace boldcast;
using namespace boldcast::app;

namespace {

// A 48³ "head" of 2 mm voxels: a textured ball of tissue (brain-preset opaque), and four
// steps of a blob of activity deep inside it, at x < 0 (the subject's right), strongest
// at step 2. From any side, the tissue hides the blob unless something cuts it open.
std::shared_ptr<const BcvFile> writeHead(const std::string& path) {
    Grid g;
    g.dims = {48, 48, 48};
    for (int a = 0; a < 3; ++a) {
        g.indexToWorld[static_cast<size_t>(a)][static_cast<size_t>(a)] = 2.0;
        g.indexToWorld[static_cast<size_t>(a)][3] = -47.0;
    }
    FloatVolume s(g);
    for (int k = 0; k < 48; ++k)
        for (int j = 0; j < 48; ++j)
            for (int i = 0; i < 48; ++i) {
                const double x = i - 23.5, y = j - 23.5, z = k - 23.5;
                if (x * x + y * y + z * z <= 21.0 * 21.0) s.at(i, j, k) = static_cast<float>(150 + 100 * ((i + 2 * j + 3 * k) % 2));
            }
    s.at(0, 0, 0) = 0.0f;
    BcvWriter w(path);
    w.setStructural(s);
    w.beginActivity(g, 4, 2.0);
    for (int t = 0; t < 4; ++t) {
        std::vector<float> a(g.voxelCount(), 0.0f);
        const float peak = t == 2 ? 6.0f : 3.0f;
        for (int k = 20; k < 28; ++k)
            for (int j = 20; j < 28; ++j)
                for (int i = 12; i < 20; ++i) {
                    const double r = std::hypot(i - 16.0, j - 24.0, k - 24.0);
                    a[g.index(i, j, k)] = static_cast<float>(peak * std::max(0.0, 1.0 - r / 5.0));
                }
        w.addStep(a.data(), 2.0 * t);
    }
    Json activity = Json::object();
    activity.set("default_threshold", Json(1.0));
    Json extra = Json::object();
    extra.set("activity", activity);
    w.finish(extra);
    return BcvFile::open(path);
}

// Pixels in the warm map's colours (red to yellow: red well above blue), not the grey anatomy.
int warmPixels(const std::vector<uint8_t>& rgba) {
    int n = 0;
    for (size_t i = 0; i < rgba.size(); i += 4)
        if (rgba[i + 3] > 0 && rgba[i] > rgba[i + 2] + 60 && rgba[i] >= rgba[i + 1]) ++n;
    return n;
}

// The frame the player draws first: the state adopting `scene` (and the cut) for the file.
std::vector<uint8_t> firstFrame(const std::shared_ptr<const BcvFile>& file, const FirstView& view, int w, int h) {
    CpuRenderer renderer(file);
    PlayerState state(view.scene, 0.0, 50.0);
    const RenderSettings resolved = renderer.resolved(view.scene);
    state.adopt(factsOf(*file, resolved), resolved, 0.0);
    state.setCut(view.cut, 0.0);
    state.setCutDepth(view.cutDepthMm, 0.0);
    std::vector<uint8_t> rgba(static_cast<size_t>(w) * h * 4);
    renderer.render(state.frameSettings(*file, w, h), rgba.data());
    return rgba;
}

}  // namespace

TEST_CASE("first view: the strongest step, cut open at its peak, shows the activity", "[state][first-view]") {
    const auto file = writeHead(::boldcast::test::scratchDir("first_view") + "/head.bcv");
    RenderSettings commandLine;  // boldcast render's defaults
    const FirstView view = firstView(*file, commandLine);
    CHECK(view.scene.time == 2);
    CHECK(view.scene.blend == shared::kBlendActivityOverAnatomy);
    CHECK(view.scene.tf.description.rfind("brain (", 0) == 0);
    CHECK(view.scene.camera.azimuthDeg == -kFirstViewAzimuthDeg);  // the blob lies at x < 0
    CHECK(view.scene.camera.elevationDeg == kFirstViewElevationDeg);
    REQUIRE(view.cut);
    // The peak voxel (16, 24, 24) is at (-15, 1, 1) mm, the centre at (0, 0, 0) mm (index 23.5):
    // the depth is the peak's distance toward the viewer, whose direction is
    // (sin az · cos el, cos az · cos el, sin el).
    const double az = -kFirstViewAzimuthDeg * M_PI / 180.0, el = kFirstViewElevationDeg * M_PI / 180.0;
    const double expected = -15.0 * std::sin(az) * std::cos(el) + 1.0 * std::cos(az) * std::cos(el) + 1.0 * std::sin(el);
    CHECK(view.cutDepthMm == Approx(expected).margin(1e-6));

    const int shown = warmPixels(firstFrame(file, view, 160, 160));
    INFO("warm pixels: " << shown);
    CHECK(shown >= 40);
    // The same camera without the cut: the tissue hides the activity (what the first view is for).
    FirstView closed = view;
    closed.cut = false;
    CHECK(warmPixels(firstFrame(file, closed, 160, 160)) == 0);
}

TEST_CASE("first view: a file without activity keeps the command line's scene", "[state][first-view]") {
    const std::string dir = ::boldcast::test::scratchDir("first_view_structural");
    Grid g;
    g.dims = {16, 16, 16};
    FloatVolume s(g, 10.0f);
    BcvWriter w(dir + "/s.bcv");
    w.setStructural(s);
    w.finish(Json::object());
    const auto file = BcvFile::open(dir + "/s.bcv");
    RenderSettings commandLine;
    commandLine.camera.azimuthDeg = 12.0;
    const FirstView view = firstView(*file, commandLine);
    CHECK_FALSE(view.cut);
    CHECK(view.scene.camera.azimuthDeg == 12.0);
    CHECK(view.scene.tf.table.empty());
}

TEST_CASE("first view: a window of most of the screen, the panel in a column beside the volume", "[state][first-view]") {
    CHECK(firstWindowSize(0, 0) == std::pair<int, int>(1280, 800));
    CHECK(firstWindowSize(1920, 1050) == std::pair<int, int>(1632, 892));
    CHECK(firstWindowSize(600, 400) == std::pair<int, int>(640, 480));
    // The panel 26 font sizes of 13 px wide, in the window a 1280 × 1024 screen gives.
    const auto [w, h] = firstWindowSize(1280, 1024);
    const WindowLayout l = windowLayout(w, 26 * 13, true);
    CHECK(l.panelWidth == 338);
    CHECK(l.volumeX == l.panelWidth);  // beside the panel, not under it
    CHECK(l.volumeX + l.volumeWidth == w);
    CHECK(l.volumeWidth >= h * 0.8);  // the volume gets the larger part
    // Never more than 40% of a narrow window; all of it when the panel is hidden.
    CHECK(windowLayout(500, 338, true).panelWidth == 200);
    const WindowLayout hidden = windowLayout(w, 338, false);
    CHECK(hidden.volumeX == 0);
    CHECK(hidden.volumeWidth == w);
}
