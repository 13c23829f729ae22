// boldcast simulate's motion and misalignment flags, run as a user would: --motion MM sets both
// peaks unless --motion-mm / --motion-deg give their own, --coreg-offset MM,DEG records its truth,
// and bad values name the flag and the value.
#include <catch2/catch.hpp>

#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "run_command.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

test::CommandResult run(const std::vector<std::string>& args, const std::string& scratch) {
    return test::runCommand(BOLDCAST_EXE, args, scratch);
}

Json readJson(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return Json::parse(std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()), path);
}

}  // namespace

TEST_CASE("cli: simulate --motion and --coreg-offset", "[cli][simulate]") {
    const std::string dir = test::scratchDir("cli-simulate-coreg");
    test::CommandResult r = run({"simulate", "-o", dir + "/sim", "--structural", "analytic", "--motion", "1.5", "--motion-deg",
                                 "0.5", "--coreg-offset", "6,4"},
                                dir);
    INFO(r.err);
    REQUIRE(r.code == 0);
    const Json sim = readJson(dir + "/sim/simulation.json");
    CHECK(sim["motion"]["peakTranslationMm"].asNumber() == 1.5);
    CHECK(sim["motion"]["peakRotationDegrees"].asNumber() == 0.5);
    CHECK(sim["coregistration"]["offsetMm"].asNumber() == 6.0);
    CHECK(sim["coregistration"]["offsetDegrees"].asNumber() == 4.0);
    // Every functional file carries the same written (lying) affine.
    const Mat4 func = readNiftiHeader(dir + "/sim/func.nii.gz").sformAffine();
    CHECK(maxAbsDifference(readNiftiHeader(dir + "/sim/func_raw.nii.gz").sformAffine(), func) == 0.0);
    CHECK(maxAbsDifference(readNiftiHeader(dir + "/sim/truth.nii.gz").sformAffine(), func) < 1e-4);

    for (const char* bad : {"6", "6,4,1", "6,x", "-1,2", "6,31", "nan,1", ",4"}) {
        r = run({"simulate", "-o", dir + "/bad", "--structural", "analytic", "--coreg-offset", bad}, dir);
        INFO(bad << ": " << r.err);
        CHECK(r.code != 0);
        CHECK(r.err.find("--coreg-offset = " + std::string(bad)) != std::string::npos);
    }
    r = run({"simulate", "-o", dir + "/bad", "--structural", "analytic", "--motion", "-2"}, dir);
    CHECK(r.code != 0);
    CHECK(r.err.find("--motion = -2") != std::string::npos);
}
