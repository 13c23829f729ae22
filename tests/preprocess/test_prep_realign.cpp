// prep's realignment stage end to end: a simulated run with known motion (2 mm / 2 deg, partly
// task-correlated) realigned by prep, its --motion-out table and .bcv motion record against the
// simulator's truth, identical bytes at 1 and 2 threads, the events-mode Dice goal on one seed,
// and the bad input of the stage.
#include <tbb/global_control.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/confounds.h"
#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
#include "boldcast/realign.h"
#include "boldcast/simulate.h"
#include "test_paths.h"
#include "verify_output.h"

using namespace boldcast;
namespace fs = std::filesystem;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Runs {
    std::string still, moved;  // folders of writeSimulatedRun: the same seed without and with motion
    std::vector<MotionParameters> truth;
};

// Seed 3 without motion and with 2 mm / 2 deg (per process: CTest runs cases as processes).
const Runs& runs() {
    static const Runs r = [] {
        Runs out;
        const std::string base = test::scratchDir("prep-realign-" + std::to_string(::getpid()));
        out.still = base + "/still";
        out.moved = base + "/moved";
        fs::create_directories(out.still);
        fs::create_directories(out.moved);
        SimulateOptions o;
        o.seed = 3;
        writeSimulatedRun(simulateRun(o), out.still);
        o.motionMm = 2.0;
        o.motionDeg = 2.0;
        const SimulatedRun moved = simulateRun(o);
        writeSimulatedRun(moved, out.moved);
        out.truth = moved.motion;
        return out;
    }();
    return r;
}

PrepOptions optionsFor(const std::string& dir, const std::string& func, const std::string& out) {
    PrepOptions o;
    o.func = dir + "/" + func;
    o.structural = dir + "/struct.nii.gz";
    o.events = dir + "/events.tsv";
    o.output = out;
    o.quiet = true;
    o.progress = false;
    o.coregister = false;  // the headers are right here; coregistration has tests of its own
    return o;
}

std::vector<char> bytesOf(const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(f), {});
}

double diceOf(const std::string& bcv) {
    return scoreAgainstTruth(bcv, runs().still + "/truth.nii.gz", runs().still + "/events.tsv").dice;
}

// RMS over the run of estimate - (truth relative to volume 0), per group: mm and degrees.
std::pair<double, double> rmsError(const std::vector<MotionParameters>& est, const std::vector<MotionParameters>& truth) {
    REQUIRE(est.size() == truth.size());
    double st = 0, sr = 0;
    for (size_t t = 0; t < est.size(); ++t) {
        const MotionParameters &e = est[t], &a = truth[t], &z = truth[0];
        const double dt[3] = {e.transX - (a.transX - z.transX), e.transY - (a.transY - z.transY), e.transZ - (a.transZ - z.transZ)};
        const double dr[3] = {e.rotX - (a.rotX - z.rotX), e.rotY - (a.rotY - z.rotY), e.rotZ - (a.rotZ - z.rotZ)};
        for (int k = 0; k < 3; ++k) {
            st += dt[k] * dt[k];
            sr += dr[k] * dr[k];
        }
    }
    const double n = 3.0 * static_cast<double>(est.size());
    return {std::sqrt(st / n), std::sqrt(sr / n) * 180.0 / kPi};
}

}  // namespace

TEST_CASE("prep --realign: the motion table and the .bcv record recover the simulator's motion", "[prep][realign]") {
    const std::string dir = test::scratchDir("prep-realign-out");
    PrepOptions o = optionsFor(runs().moved, "func_raw.nii.gz", dir + "/moved.bcv");
    o.motionOut = dir + "/motion.tsv";
    o.vdb = dir + "/moved.vdb";
    const Json s = runPrep(o);
    test::verifyOutput(o.output, o.vdb);

    // The table: fMRIPrep's columns, one row a volume, FD n/a first; it reads back as --confounds.
    const ConfoundsTable table = readConfoundsTsv(o.motionOut);
    REQUIRE(table.rows == runs().truth.size());
    const std::vector<std::string> names = {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z", "framewise_displacement"};
    CHECK(table.names == names);
    CHECK(table.missing[6][0]);
    std::vector<MotionParameters> est(table.rows);
    for (size_t t = 0; t < table.rows; ++t)
        est[t] = {table.columns[0][t], table.columns[1][t], table.columns[2][t], table.columns[3][t], table.columns[4][t], table.columns[5][t]};
    const auto [mm, deg] = rmsError(est, runs().truth);
    INFO("RMS error " << mm << " mm, " << deg << " deg");
    CHECK(mm <= 0.1);
    CHECK(deg <= 0.1);
    // FD is Power's of the estimates.
    const std::vector<double> fd = powerFramewiseDisplacement(est);
    for (size_t t = 1; t < table.rows; ++t) CHECK(table.columns[6][t] == Approx(fd[t]).margin(1e-6));

    // The .bcv's motion record says the same, and the summary records the stage.
    const auto f = BcvFile::open(o.output);
    const Json& rec = f->metadata()["motion"];
    CHECK(rec["framewise_displacement"].size() == table.rows);
    CHECK(rec["framewise_displacement"][5].asNumber() == Approx(fd[5]).margin(1e-6));
    CHECK(rec["source"].asString() == "realignment");
    CHECK(rec["parameters"]["rot_y"].size() == table.rows);
    CHECK(rec["parameters"]["trans_z"][17].asNumber() == Approx(est[17].transZ).margin(1e-6));
    CHECK(s["realign"]["reference"].asString() == "mean");
    CHECK(s["realign"]["max_translation_mm"].asNumber() > 1.5);
    bool staged = false;
    for (const Json& st : s["stages"].items()) staged = staged || st["stage"].asString() == "realign";
    CHECK(staged);
    // Events mode takes the six estimates as regressors by default.
    CHECK(s["confound_columns"].size() == 6);
    CHECK(s["confound_columns"][0].asString() == "realign:trans_x");
}

TEST_CASE("prep --realign: identical bytes at 1 and 2 threads", "[prep][realign]") {
    const std::string dir = test::scratchDir("prep-realign-threads");
    std::vector<char> a, b;
    for (int threads : {1, 2}) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(threads));
        PrepOptions o = optionsFor(runs().moved, "func_raw.nii.gz", dir + "/t" + std::to_string(threads) + ".bcv");
        o.motionOut = dir + "/t" + std::to_string(threads) + ".tsv";
        runPrep(o);
        (threads == 1 ? a : b) = bytesOf(o.motionOut);
        if (threads == 2) CHECK(bytesOf(dir + "/t1.bcv") == bytesOf(o.output));
    }
    CHECK(!a.empty());
    CHECK(a == b);
}

TEST_CASE("prep --realign: events-mode Dice with motion is at least 0.9 x the still run's (seed 3)", "[prep][realign]") {
    const std::string dir = test::scratchDir("prep-realign-dice");
    PrepOptions still = optionsFor(runs().still, "func.nii.gz", dir + "/still.bcv");
    still.realign = false;
    runPrep(still);
    PrepOptions raw = optionsFor(runs().moved, "func_raw.nii.gz", dir + "/raw.bcv");
    raw.realign = false;
    runPrep(raw);
    PrepOptions realigned = optionsFor(runs().moved, "func_raw.nii.gz", dir + "/realigned.bcv");
    runPrep(realigned);
    const double dStill = diceOf(still.output), dRaw = diceOf(raw.output), dRealigned = diceOf(realigned.output);
    INFO("Dice still " << dStill << ", moved without realignment " << dRaw << ", realigned " << dRealigned);
    CHECK(dStill > 0.8);
    CHECK(dRaw < 0.7 * dStill);  // the motion matters here
    CHECK(dRealigned >= 0.9 * dStill);
}

TEST_CASE("prep --realign: a still run stays still, and --fd-censor takes realignment's displacement", "[prep][realign]") {
    const std::string dir = test::scratchDir("prep-realign-still");
    PrepOptions o = optionsFor(runs().still, "func.nii.gz", dir + "/still.bcv");
    o.motionOut = dir + "/still.tsv";
    o.mode = "design-free";
    runPrep(o);
    const ConfoundsTable t = readConfoundsTsv(o.motionOut);
    double worst = 0.0;
    for (size_t c = 0; c < 6; ++c)
        for (double v : t.columns[c]) worst = std::max(worst, std::fabs(c < 3 ? v : v * 50.0));  // radians at 50 mm
    INFO("the largest estimate on a still head: " << worst << " mm");
    CHECK(worst < 0.05);  // mm: the noise's, within half the accuracy goal of 0.1 mm

    PrepOptions cens = optionsFor(runs().moved, "func_raw.nii.gz", dir + "/censored.bcv");
    cens.fdCensor = 0.5;
    cens.motionOut = dir + "/moved.tsv";
    const Json s = runPrep(cens);
    const ConfoundsTable m = readConfoundsTsv(cens.motionOut);
    std::vector<int64_t> expected;
    for (size_t r = 1; r < m.rows; ++r)
        if (m.columns[6][r] > 0.5) expected.push_back(static_cast<int64_t>(r));
    REQUIRE(!expected.empty());
    const auto file = BcvFile::open(cens.output);
    const Json& censored = file->metadata()["activity"]["censored"];
    std::vector<int64_t> got;
    for (const Json& c : censored.items()) got.push_back(c.asInt());
    CHECK(got == expected);
    CHECK(s["censored_fraction"].asNumber() == Approx(static_cast<double>(expected.size()) / static_cast<double>(m.rows)));
}

TEST_CASE("prep --realign: --skip-volumes leaves n/a rows, and --realign-ref N with cubic interpolation runs", "[prep][realign]") {
    const std::string dir = test::scratchDir("prep-realign-skip");
    PrepOptions o = optionsFor(runs().moved, "func_raw.nii.gz", dir + "/skip.bcv");
    o.skipVolumes = 2;
    o.realignRef = "10";
    o.realignInterp = "cubic";
    o.motionOut = dir + "/skip.tsv";
    const Json s = runPrep(o);
    const ConfoundsTable t = readConfoundsTsv(o.motionOut);
    REQUIRE(t.rows == runs().truth.size());
    CHECK(t.missing[0][0]);
    CHECK(t.missing[5][1]);
    CHECK(!t.missing[0][2]);
    CHECK(t.missing[6][2]);  // FD n/a at the first realigned row
    // To volume 10 (of the kept ones): that row is the identity.
    for (size_t c = 0; c < 6; ++c) CHECK(std::fabs(t.columns[c][12]) < 1e-9);
    CHECK(s["realign"]["interpolation"].asString() == "cubic");
}

TEST_CASE("prep --realign: bad input is a clear error and leaves no output", "[prep][realign]") {
    const std::string dir = test::scratchDir("prep-realign-bad");
    const auto expectError = [&](PrepOptions o, const std::string& needle) {
        INFO(needle);
        CHECK_THROWS_WITH(runPrep(o), Catch::Contains(needle));
        CHECK(!fs::exists(o.output));
        if (!o.motionOut.empty()) CHECK(!fs::exists(o.motionOut));
    };
    PrepOptions o = optionsFor(runs().moved, "func_raw.nii.gz", dir + "/bad.bcv");
    o.motionOut = dir + "/bad.tsv";
    {
        PrepOptions b = o;
        b.realignRef = "126";
        expectError(b, "--realign-ref");
    }
    {
        PrepOptions b = o;
        b.realignRef = "middle";
        expectError(b, "expected first, mean or a kept volume");
    }
    {
        PrepOptions b = o;
        b.realignInterp = "sinc";
        expectError(b, "--realign-interp");
    }
    {
        PrepOptions b = o;
        b.motionRegressors = "12";
        expectError(b, "--motion-regressors");
    }
    {
        PrepOptions b = o;
        b.realign = false;
        expectError(b, "--motion-out needs realignment");
    }
    {
        PrepOptions b = o;
        b.motionOut.clear();
        b.realign = false;
        b.fdCensor = 0.5;
        expectError(b, "--fd-censor with --no-realign needs --confounds");
    }
    {
        // Two volumes: too short to realign (prep itself takes two).
        NiftiImage src = readNifti(runs().moved + "/func_raw.nii.gz");
        NiftiHeader h = src.header;
        h.dims[3] = 2;
        const size_t bytes = static_cast<size_t>(h.voxelsPerVolume()) * 2 * sizeof(int16_t);
        std::vector<uint8_t> data(src.bytes(), src.bytes() + bytes);
        writeNifti(dir + "/short.nii.gz", NiftiImage(h, data));
        PrepOptions b = o;
        b.func = dir + "/short.nii.gz";
        b.events.clear();
        expectError(b, "realignment needs at least 3 volumes; give --no-realign");
    }
    {
        // A blob that moves 5 mm a volume: 25 mm from the first by the last, past the 20 mm bound.
        NiftiHeader h = makeHeader({64, 16, 3, 6}, DataType::Float32);
        h.pixdim[4] = 2.0;
        std::vector<float> v(64 * 16 * 3 * 6, 0.0f);
        for (int t = 0; t < 6; ++t)
            for (int k = 0; k < 3; ++k)
                for (int j = 0; j < 16; ++j)
                    for (int i = 0; i < 64; ++i) {
                        const double x = i - 12.0 - 5.0 * t, y = j - 7.5;
                        v[static_cast<size_t>(i + 64 * (j + 16 * (k + 3 * t)))] =
                            static_cast<float>(1000.0 * std::exp(-(x * x + y * y) / 18.0) + 10.0);
                    }
        std::vector<uint8_t> bytes(v.size() * 4);
        std::memcpy(bytes.data(), v.data(), bytes.size());
        writeNifti(dir + "/drift.nii", NiftiImage(h, bytes));
        PrepOptions b;
        b.func = dir + "/drift.nii";
        b.output = dir + "/drift.bcv";
        b.quiet = true;
        b.progress = false;
        b.fwhm = 0;
        try {
            runPrep(b);
            FAIL("a blob drifting off the grid realigned without a word");
        } catch (const Error& e) {
            const std::string what = e.what();
            INFO(what);
            CHECK(what.find(b.func) != std::string::npos);
            CHECK((what.find("volume") != std::string::npos || what.find("left the grid") != std::string::npos));
        }
        CHECK(!fs::exists(b.output));
    }
}

TEST_CASE("prep --realign: a NaN in one volume of a moving run is masked out and spreads nowhere", "[prep][realign]") {
    const std::string dir = test::scratchDir("prep-realign-nan");
    NiftiImage run = readNifti(runs().moved + "/func_raw.nii.gz");
    NiftiHeader h = run.header;
    h.datatype = DataType::Float32;
    h.bitpix = 32;
    const uint64_t V = h.voxelsPerVolume(), N = run.voxelCount();
    std::vector<float> v(N);
    run.valuesToFloat(v.data(), 0, N);
    const uint64_t at = 32 + 64 * (32 + 64 * 12);  // a voxel inside the brain
    v[5 * V + at] = std::nanf("");
    std::vector<uint8_t> bytes(N * 4);
    std::memcpy(bytes.data(), v.data(), bytes.size());
    writeNifti(dir + "/nan.nii", NiftiImage(h, bytes));
    PrepOptions o = optionsFor(runs().moved, "func_raw.nii.gz", dir + "/nan.bcv");
    o.func = dir + "/nan.nii";
    o.activityNifti = dir + "/nan_activity.nii";
    const Json s = runPrep(o);
    CHECK(s["nonfinite_voxels"].asInt() == 1);
    const NiftiImage act = readNifti(o.activityNifti);
    std::vector<float> a(act.voxelCount());
    act.valuesToFloat(a.data(), 0, a.size());
    size_t nonFinite = 0;
    for (float x : a) nonFinite += !std::isfinite(x);
    CHECK(nonFinite == 0);
    for (int64_t t = 0; t < h.dims[3]; ++t) CHECK(a[static_cast<size_t>(t) * V + at] == 0.0f);
}

TEST_CASE("prep --no-realign with a confounds table: the table's motion columns are the record's parameters", "[prep][realign]") {
    const std::string dir = test::scratchDir("prep-realign-table");
    PrepOptions o = optionsFor(runs().moved, "func.nii.gz", dir + "/table.bcv");
    o.realign = false;
    o.confounds = runs().moved + "/confounds.tsv";
    o.confoundStrategy = "motion6";
    runPrep(o);
    const ConfoundsTable table = readConfoundsTsv(o.confounds);
    const auto f = BcvFile::open(o.output);
    const Json& rec = f->metadata()["motion"];
    CHECK(rec["source"].asString() == "confounds");
    REQUIRE(rec["parameters"]["rot_z"].size() == table.rows);
    for (size_t t : {size_t(0), size_t(40), table.rows - 1})
        CHECK(rec["parameters"]["rot_z"][t].asNumber() == Approx(table.columns[table.find("rot_z")][t]).margin(1e-12));
}

TEST_CASE("NiftiImage::storeValues is valuesToFloat's inverse, rounding and holding integers to their range", "[nifti][realign]") {
    NiftiHeader h = makeHeader({4, 1, 1, 1}, DataType::Int16);
    h.sclSlope = 2.0;
    h.sclInter = 10.0;
    std::vector<uint8_t> raw(8, 0);
    NiftiImage img(h, raw);
    img.makeWritable();
    const float in[4] = {10.0f, 13.1f, 1e9f, -1e9f};
    CHECK(img.storeValues(in, 0, 4) == 2);
    float out[4];
    img.valuesToFloat(out, 0, 4);
    CHECK(out[0] == 10.0f);
    CHECK(out[1] == 14.0f);  // (13.1 - 10) / 2 = 1.55 -> 2 -> 14
    CHECK(out[2] == Approx(32767.0 * 2 + 10));
    CHECK(out[3] == Approx(-32768.0 * 2 + 10));
    CHECK_THROWS_WITH(img.storeValues(in, 2, 4), Catch::Contains("outside"));
}
