// prep's coregistration stage end to end: a simulated run whose functional header is off the
// structural by a known 6 mm / 4 deg, coregistered by prep (after realignment), the correction
// against the simulator's, the .bcv's and the activity NIfTI's affine corrected by it, and
// --trust-headers leaving the headers alone.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>

#include "boldcast/bcv.h"
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
#include "boldcast/realign.h"
#include "boldcast/simulate.h"
#include "test_paths.h"

using namespace boldcast;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Offset {
    std::string dir;
    Mat4 truth = identity4();  // the correction: the true affine is truth · the written one
};

const Offset& offsetRun() {
    static const Offset r = [] {
        Offset out;
        out.dir = test::scratchDir("prep-coreg-" + std::to_string(::getpid()));
        SimulateOptions o;
        o.seed = 2;
        o.coregOffsetMm = 6.0;
        o.coregOffsetDeg = 4.0;
        o.motionMm = 1.0;
        o.motionDeg = 1.0;
        const SimulatedRun run = simulateRun(o);
        writeSimulatedRun(run, out.dir);
        out.truth = run.coregistration;
        return out;
    }();
    return r;
}

PrepOptions optionsFor(const std::string& out) {
    PrepOptions o;
    o.func = offsetRun().dir + "/func_raw.nii.gz";
    o.structural = offsetRun().dir + "/struct.nii.gz";
    o.events = offsetRun().dir + "/events.tsv";
    o.output = out;
    o.quiet = true;
    o.progress = false;
    return o;
}

// How far two affines of one grid place its centre apart (mm), and the angle between their
// rotations (degrees).
std::pair<double, double> apart(const Mat4& a, const Mat4& b, const std::array<int64_t, 3>& dims) {
    const Vec3 idx{0.5 * static_cast<double>(dims[0] - 1), 0.5 * static_cast<double>(dims[1] - 1), 0.5 * static_cast<double>(dims[2] - 1)};
    const Vec3 pa = transformPoint(a, idx), pb = transformPoint(b, idx);
    const double mm = std::sqrt((pa[0] - pb[0]) * (pa[0] - pb[0]) + (pa[1] - pb[1]) * (pa[1] - pb[1]) + (pa[2] - pb[2]) * (pa[2] - pb[2]));
    // The rotation between the two: trace(R_a^T R_b) from their unit column directions.
    double trace = 0.0;
    for (int c = 0; c < 3; ++c) {
        double na = 0, nb = 0, dot = 0;
        for (int r = 0; r < 3; ++r) {
            na += a[r][c] * a[r][c];
            nb += b[r][c] * b[r][c];
        }
        for (int r = 0; r < 3; ++r) dot += a[r][c] * b[r][c];
        trace += dot / std::sqrt(na * nb);
    }
    const double angle = std::acos(std::clamp((trace - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / kPi;
    return {mm, angle};
}

}  // namespace

TEST_CASE("prep --coregister: a 6 mm / 4 deg header offset is corrected within 0.5 mm / 0.5 deg, in every output", "[prep][coregister]") {
    const std::string dir = test::scratchDir("prep-coreg-out");
    PrepOptions o = optionsFor(dir + "/coreg.bcv");
    o.activityNifti = dir + "/coreg.nii.gz";
    const Json s = runPrep(o);

    const NiftiImage written = readNifti(o.func);
    const Mat4 header = written.header.bestAffine();
    const std::array<int64_t, 3> dims{written.header.dims[0], written.header.dims[1], written.header.dims[2]};
    const Mat4 trueAffine = multiply(offsetRun().truth, header);
    const auto headersOff = apart(header, trueAffine, dims);
    INFO("the headers are " << headersOff.first << " mm / " << headersOff.second << " deg off");
    CHECK(headersOff.first > 5.0);
    CHECK(headersOff.second > 3.5);

    const auto f = BcvFile::open(o.output);
    const auto [mm, deg] = apart(f->functionalGrid().indexToWorld, trueAffine, dims);
    INFO("coregistered: " << mm << " mm, " << deg << " deg from the truth");
    CHECK(mm < 0.5);
    CHECK(deg < 0.5);

    // The record: the correction, the NMI gained, both affines; the activity NIfTI carries the same affine.
    const Json& rec = s["coregister"];
    CHECK(rec["improved"].asBool());
    CHECK(rec["nmi"].asNumber() > rec["nmi_headers"].asNumber());
    const Json& prov = f->metadata()["provenance"]["parameters"]["coregister"];
    CHECK(prov["correction"]["trans_x"].asNumber() == Approx(rec["correction"]["trans_x"].asNumber()));
    const NiftiImage act = readNifti(o.activityNifti, NiftiReadOptions{true});
    const Mat4 actAffine = act.header.bestAffine();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) CHECK(actAffine[r][c] == Approx(f->functionalGrid().indexToWorld[r][c]).margin(1e-4));
    bool staged = false;
    for (const Json& st : s["stages"].items()) staged = staged || st["stage"].asString() == "coregister";
    CHECK(staged);

    // The truth map keeps the written header; Dice compares voxel for voxel, so it is unaffected.
    CHECK(scoreAgainstTruth(o.output, offsetRun().dir + "/truth.nii.gz", o.events).dice > 0.7);
}

TEST_CASE("prep --trust-headers: no coregistration, the header's affine as it is", "[prep][coregister]") {
    const std::string dir = test::scratchDir("prep-coreg-trust");
    PrepOptions o = optionsFor(dir + "/trust.bcv");
    o.coregister = false;
    const Json s = runPrep(o);
    CHECK(s["coregister"].isNull());
    const Mat4 header = readNifti(o.func, NiftiReadOptions{true}).header.bestAffine();
    const auto f = BcvFile::open(o.output);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) CHECK(f->functionalGrid().indexToWorld[r][c] == Approx(header[r][c]).margin(1e-9));
    for (const Json& st : s["stages"].items()) CHECK(st["stage"].asString() != "coregister");
}
