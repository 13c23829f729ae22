// Files with only one of the two volumes: modes that need the missing one are clear errors.
#include <catch2/catch.hpp>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/raycast.h"
#include "test_paths.h"

using namespace boldcast;

TEST_CASE("render: functional-only and structural-only files reject the modes they cannot show", "[render]") {
    const std::string dir = test::scratchDir("render-partial-files");
    Grid g;
    g.dims = {12, 10, 8};
    {
        BcvWriter w(dir + "/func.bcv", {});
        w.beginActivity(g, 2, 2.0);
        std::vector<float> a(g.voxelCount(), 0.0f);
        a[g.index(5, 5, 4)] = 6.0f;
        w.addStep(a.data(), 0.0);
        w.addStep(a.data(), 2.0);
        w.finish(Json::object());
    }
    {
        BcvWriter w(dir + "/struct.bcv", {});
        FloatVolume s(g, 100.0f);
        w.setStructural(s);
        w.finish(Json::object());
    }
    CpuRenderer func(BcvFile::open(dir + "/func.bcv")), anat(BcvFile::open(dir + "/struct.bcv"));
    std::vector<uint8_t> img(32 * 32 * 4);
    RenderSettings s;
    s.width = s.height = 32;
    for (bool skip : {true, false}) {
        s.skip = skip;
        for (int mode : {shared::kModeStructural, shared::kModeMip, shared::kModeMinIp}) {
            s.mode = mode;
            CHECK_THROWS_WITH(func.render(s, img.data()), Catch::Contains("needs a structural volume"));
        }
        s.mode = shared::kModeActivity;
        CHECK_THROWS_WITH(anat.render(s, img.data()), Catch::Contains("needs activity"));
        s.mode = shared::kModeCombined;
        CHECK_NOTHROW(func.render(s, img.data()));
        CHECK_NOTHROW(anat.render(s, img.data()));
    }
}
