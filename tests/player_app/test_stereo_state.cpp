// PlayerState's stereo pair: V cycles the layouts, the separation's range, the
// perspective camera a pair needs, and frame sizes the layout can halve.
#include <catch2/catch.hpp>

#include "app/player_state.h"
#include "boldcast/stereo.h"
#include "state_fixture.h"

using namespace boldcast;
using namespace boldcast::app;
using boldcast::app::test::midState;

TEST_CASE("stereo: V cycles off, side by side, top-bottom, anaglyph and back, each a change", "[state][stereo]") {
    PlayerState p = midState();
    CHECK(p.stereo().layout == StereoLayout::Off);
    CHECK(p.stereo().eyeSeparationMm == 64.0);
    const StereoLayout order[] = {StereoLayout::SideBySide, StereoLayout::TopBottom, StereoLayout::Anaglyph, StereoLayout::Off};
    double now = 10.0;
    for (const StereoLayout expected : order) {
        REQUIRE(p.key(Key::V, false, false, now));
        CHECK(p.stereo().layout == expected);
        CHECK(p.moving(now));
        now += 10.0;
        CHECK_FALSE(p.moving(now));
    }
    // A toggle: a held V does not cycle on.
    CHECK_FALSE(p.key(Key::V, false, true, now));
    p.cycleStereo(-1, now);
    CHECK(p.stereo().layout == StereoLayout::Anaglyph);
}

TEST_CASE("stereo: the pair needs the perspective camera, and the separation stays 0..200 mm", "[state][stereo]") {
    PlayerState p = midState();
    p.setPerspective(false, 1.0);
    p.setStereoLayout(StereoLayout::Anaglyph, 1.0);
    CHECK(p.settings().camera.perspective);  // stereo on: perspective
    p.dispatch(Action::ToggleProjection, 2.0);
    CHECK_FALSE(p.settings().camera.perspective);
    CHECK(p.stereo().layout == StereoLayout::Off);  // orthographic: stereo off
    p.setEyeSeparation(250.0, 3.0);
    CHECK(p.stereo().eyeSeparationMm == 200.0);
    p.setEyeSeparation(-3.0, 3.0);
    CHECK(p.stereo().eyeSeparationMm == 0.0);
    p.setEyeSeparation(30.0, 3.0);
    CHECK(p.stereo().eyeSeparationMm == 30.0);
}

TEST_CASE("stereo: the frame loses at most a pixel so that the layout halves it", "[state][stereo]") {
    PlayerState p = midState();
    CHECK(p.stereoFrameSize(641, 481) == std::pair<int, int>(641, 481));
    p.setStereoLayout(StereoLayout::SideBySide, 1.0);
    CHECK(p.stereoFrameSize(641, 481) == std::pair<int, int>(640, 481));
    CHECK(p.stereoFrameSize(1, 1) == std::pair<int, int>(2, 1));
    p.setStereoLayout(StereoLayout::TopBottom, 1.0);
    CHECK(p.stereoFrameSize(641, 481) == std::pair<int, int>(641, 480));
    p.setStereoLayout(StereoLayout::Anaglyph, 1.0);
    CHECK(p.stereoFrameSize(641, 481) == std::pair<int, int>(641, 481));
    // Every size it gives splits: eyeSettings accepts the frame.
    for (const StereoLayout layout : {StereoLayout::SideBySide, StereoLayout::TopBottom, StereoLayout::Anaglyph}) {
        p.setStereoLayout(layout, 1.0);
        for (const int w : {1, 2, 3, 640, 641})
            for (const int h : {1, 2, 3, 480, 481}) {
                const auto [fw, fh] = p.stereoFrameSize(w, h);
                RenderSettings s = p.settings();
                s.width = fw;
                s.height = fh;
                CHECK_NOTHROW(eyeSettings(s, p.stereo(), Eye::Left));
            }
    }
}
