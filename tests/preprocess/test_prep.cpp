// boldcast prep end to end: simulate -> prep -> verify, scored against the simulator's truth.
#include <tbb/global_control.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
#include "boldcast/simulate.h"
#include "test_paths.h"
#include "verify_output.h"

using namespace boldcast;
namespace fs = std::filesystem;

namespace {

// One seed-size simulated run shared by the tests (simulating takes a few seconds).
const std::string& simulatedDir() {
    static const std::string dir = [] {
        // Per process: CTest runs test cases as parallel processes, and scratchDir empties its folder.
        const std::string d = test::scratchDir("prep-sim-" + std::to_string(::getpid()));
        SimulateOptions o;
        o.seed = 7;
        writeSimulatedRun(simulateRun(o), d);
        return d;
    }();
    return dir;
}

PrepOptions baseOptions(const std::string& out) {
    PrepOptions o;
    o.func = simulatedDir() + "/func.nii.gz";
    o.structural = simulatedDir() + "/struct.nii.gz";
    o.output = out;
    o.quiet = true;
    o.progress = false;
    return o;
}

std::vector<char> bytesOf(const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(f), {});
}

double dice(const std::string& bcv) {
    return scoreAgainstTruth(bcv, simulatedDir() + "/truth.nii.gz", simulatedDir() + "/events.tsv").dice;
}

}  // namespace

// Bars set from measurement (seeds 1-3 and 7 give design-free 0.60-0.64, events
// 0.88-0.90, the seed's raw difference 0.006-0.011); see docs/prep.md.
TEST_CASE("prep: design-free default, events mode and the seed's raw difference scored against the truth", "[prep]") {
    const std::string dir = test::scratchDir("prep-dice");
    PrepOptions free = baseOptions(dir + "/free.bcv");
    free.activityNifti = dir + "/free_activity.nii.gz";
    free.vdb = dir + "/free.vdb";
    const Json s = runPrep(free);
    test::verifyOutput(free.output, free.vdb);
    const double dFree = dice(free.output);

    PrepOptions events = baseOptions(dir + "/events.bcv");
    events.events = simulatedDir() + "/events.tsv";
    events.vdb = dir + "/events.vdb";
    const Json se = runPrep(events);
    test::verifyOutput(events.output, events.vdb);
    const double dEvents = dice(events.output);

    // The research's method: raw difference from the first volume, no filtering, one threshold.
    PrepOptions seed = baseOptions(dir + "/seed.bcv");
    seed.structural.clear();
    seed.units = "diff";
    seed.fwhm = 0;
    seed.tsigma = 0;
    seed.baseline = "first:1";
    seed.minCluster = 0;
    seed.powerZ = 0;
    seed.vdb = dir + "/seed.vdb";
    runPrep(seed);
    test::verifyOutput(seed.output, seed.vdb);
    const double dSeed = dice(seed.output);

    INFO("design-free " << dFree << ", events " << dEvents << ", seed diff " << dSeed);
    CHECK(dFree > 0.5);
    CHECK(dEvents > 0.8);
    CHECK(dSeed < 0.05);
    CHECK(dFree > 10 * dSeed);
    CHECK(dEvents > 10 * dSeed);
    CHECK(s["mode"].asString() == "design-free");
    CHECK(s["default_threshold"].asNumber() >= s["floor_threshold"].asNumber());
    // Every stage that ran is timed, in order; each mode runs its own model.
    auto stageNames = [](const Json& summary) {
        std::vector<std::string> names;
        for (size_t i = 0; i < summary["stages"].size(); ++i) {
            names.push_back(summary["stages"][i]["stage"].asString());
            CHECK(summary["stages"][i]["seconds"].asNumber() >= 0.0);
        }
        return names;
    };
    CHECK(stageNames(s) == std::vector<std::string>{"read", "realign", "coregister", "mask", "smoothing_temporal_model", "significance", "cleanup_write"});
    CHECK(stageNames(se) == std::vector<std::string>{"read", "realign", "coregister", "mask", "smoothing_glm", "significance", "cleanup_write"});
}

TEST_CASE("prep: output verifies, carries provenance, and --activity-nifti matches the .bcv within quantization", "[prep]") {
    const std::string dir = test::scratchDir("prep-verify");
    PrepOptions o = baseOptions(dir + "/run.bcv");
    o.vdb = dir + "/run.vdb";
    o.vdbSequence = dir + "/seq";
    o.activityNifti = dir + "/activity.nii.gz";
    runPrep(o);
    test::verifyOutput(o.output, o.vdb);
    const auto f = BcvFile::open(o.output);
    CHECK(f->hasStructural());
    CHECK(f->timesteps() == 126);
    CHECK(f->trSeconds() == Approx(3.0));
    const Json& m = f->metadata();
    CHECK(m["activity"]["units"].asString() == "z");
    CHECK(m["activity"]["mode"].asString() == "design-free");
    CHECK(m["provenance"]["parameters"]["fwhm_mm"].asNumber() == 5.0);
    CHECK(m["provenance"]["parameters"]["polort"].asInt() == 1 + (126 * 3) / 150);
    CHECK(m["provenance"]["parameters"]["baseline"].asString() == "median");
    CHECK(m["display"]["window"].size() == 2);

    // The activity NIfTI: float32 4D on the functional grid with its (coregistered) affine, same values.
    const NiftiImage a = readNifti(o.activityNifti);
    const NiftiImage func = readNifti(o.func);
    REQUIRE(a.header.datatype == DataType::Float32);
    REQUIRE(a.header.ndim == 4);
    CHECK(a.header.dims[3] == 126);
    CHECK(maxAbsDifference(a.header.bestAffine(), f->functionalGrid().indexToWorld) < 1e-4);
    // Coregistration moved the simulator's right headers by a fraction of a millimetre at most.
    CHECK(maxAbsDifference(a.header.bestAffine(), func.header.bestAffine()) < 0.5);
    const uint64_t V = f->functionalGrid().voxelCount();
    uint64_t nonzero = 0;
    for (int64_t t = 0; t < f->timesteps(); t += 5) {
        const FloatVolume b = f->stepActivity(t);
        const double halfStep = f->stepInfo(t).scale * 0.5 * 1.001;
        for (uint64_t i = 0; i < V; ++i) {
            const double v = a.value(static_cast<uint64_t>(t) * V + i);
            // Half a quantization step, plus float32's rounding of a value near the step's top
            // (|v| up to 32767 steps: 2^-23 of that is 0.4 % of a step).
            REQUIRE(std::fabs(v - b.voxels[i]) <= halfStep + std::fabs(v) * 2.4e-7);
            nonzero += v != 0;
        }
    }
    CHECK(nonzero > 0);
    // The sequence: structural.vdb and one file per step, frame numbers from 1.
    CHECK(fs::exists(o.vdbSequence + "/structural.vdb"));
    CHECK(fs::exists(o.vdbSequence + "/activity_0001.vdb"));
    CHECK(fs::exists(o.vdbSequence + "/activity_0126.vdb"));
    CHECK_FALSE(fs::exists(o.vdbSequence + "/activity_0127.vdb"));
}

TEST_CASE("prep: byte-identical outputs at any thread count, and reruns replace outputs", "[prep]") {
    const std::string dir = test::scratchDir("prep-determinism");
    PrepOptions o = baseOptions(dir + "/one.bcv");
    o.vdb = dir + "/one.vdb";
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        runPrep(o);
    }
    PrepOptions p = o;
    p.output = dir + "/many.bcv";
    p.vdb = dir + "/many.vdb";
    {
        tbb::global_control many(tbb::global_control::max_allowed_parallelism, 4);
        runPrep(p);
    }
    const auto a = bytesOf(o.output), b = bytesOf(p.output);
    REQUIRE(a.size() > 4096);
    // The output names differ and nothing else may: the provenance records inputs, not outputs.
    CHECK(a == b);
    CHECK(bytesOf(o.vdb) == bytesOf(p.vdb));
    test::verifyOutput(o.output, o.vdb);
    runPrep(o);
    CHECK(bytesOf(o.output) == a);
    test::verifyOutput(o.output, o.vdb);
}

TEST_CASE("prep: functional-only runs brick the functional grid", "[prep]") {
    const std::string dir = test::scratchDir("prep-func-only");
    PrepOptions o = baseOptions(dir + "/f.bcv");
    o.structural.clear();
    o.units = "psc";
    o.vdb = dir + "/f.vdb";
    runPrep(o);
    test::verifyOutput(o.output, o.vdb);
    const auto f = BcvFile::open(o.output);
    CHECK_FALSE(f->hasStructural());
    CHECK(f->bricks().volumeDims == f->functionalGrid().dims);
    CHECK(f->metadata()["activity"]["units"].asString() == "psc");
}

TEST_CASE("prep: bad inputs are clear errors and leave no output", "[prep]") {
    const std::string dir = test::scratchDir("prep-bad");
    auto expectError = [&](PrepOptions o, const std::string& needle) {
        INFO("expecting an error containing '" << needle << "'");
        CHECK_THROWS_WITH(runPrep(o), Catch::Contains(needle));
        CHECK_FALSE(fs::exists(o.output));
        for (const auto& e : fs::directory_iterator(dir)) CHECK(e.path().filename().string().find(".tmp-") == std::string::npos);
    };
    const NiftiImage func = readNifti(simulatedDir() + "/func.nii.gz");

    // A 3D functional volume.
    {
        NiftiHeader h = makeHeader({4, 4, 4}, DataType::Float32);
        writeNifti(dir + "/3d.nii", NiftiImage(h, std::vector<uint8_t>(64 * 4, 0)));
        PrepOptions o = baseOptions(dir + "/out.bcv");
        o.func = dir + "/3d.nii";
        expectError(o, "dim[4]");
    }
    // A single volume.
    {
        NiftiHeader h = makeHeader({4, 4, 4, 1}, DataType::Float32);
        writeNifti(dir + "/1vol.nii", NiftiImage(h, std::vector<uint8_t>(64 * 4, 0)));
        PrepOptions o = baseOptions(dir + "/out.bcv");
        o.func = dir + "/1vol.nii";
        expectError(o, "at least 2 volumes");
    }
    // No TR in the header (and none given), then with --tr it works.
    {
        NiftiHeader h = makeHeader({6, 6, 6, 8}, DataType::Float32);
        h.pixdim[4] = 0;
        std::vector<float> v(6 * 6 * 6 * 8);
        for (size_t i = 0; i < v.size(); ++i) v[i] = 100.0f + static_cast<float>(i % 7);
        std::vector<uint8_t> bytes(v.size() * 4);
        std::memcpy(bytes.data(), v.data(), bytes.size());
        writeNifti(dir + "/notr.nii", NiftiImage(h, bytes));
        PrepOptions o = baseOptions(dir + "/out.bcv");
        o.func = dir + "/notr.nii";
        o.structural.clear();
        o.realign = false;  // a pattern that shifts by a voxel a volume: realignment chases it off the grid
        expectError(o, "--tr");
        o.tr = 2.0;
        o.output = dir + "/notr.bcv";
        o.vdb = dir + "/notr.vdb";
        CHECK_NOTHROW(runPrep(o));
        test::verifyOutput(o.output, o.vdb);
        fs::remove(o.output);
        fs::remove(o.vdb);
    }
    // Structural and functional that do not overlap: both boxes printed.
    {
        NiftiHeader h = makeHeader({10, 10, 10}, DataType::UInt8);
        Mat4 a = identity4();
        a[0][3] = 5000;
        setAffine(h, a);
        writeNifti(dir + "/far.nii", NiftiImage(h, std::vector<uint8_t>(1000, 50)));
        PrepOptions o = baseOptions(dir + "/out.bcv");
        o.structural = dir + "/far.nii";
        expectError(o, "do not overlap");
        expectError(o, "x 4999.5..5009.5");
    }
    // Events past the end of the run.
    {
        std::ofstream(dir + "/late.tsv") << "onset\tduration\ttrial_type\n30\t30\ttask\n9000\t30\ttask\n";
        PrepOptions o = baseOptions(dir + "/out.bcv");
        o.events = dir + "/late.tsv";
        expectError(o, "line 3");
    }
    // A mask matching neither grid.
    {
        NiftiHeader h = makeHeader({7, 7, 7}, DataType::UInt8);
        writeNifti(dir + "/mask.nii", NiftiImage(h, std::vector<uint8_t>(343, 1)));
        PrepOptions o = baseOptions(dir + "/out.bcv");
        o.mask = dir + "/mask.nii";
        expectError(o, "matches neither");
    }
    // A failure after the sequence folder was written (the activity NIfTI cannot
    // replace a folder): its temporary folder goes too, and no sequence appears.
    {
        fs::create_directory(dir + "/a-folder.nii.gz");
        PrepOptions o = baseOptions(dir + "/out.bcv");
        o.vdbSequence = dir + "/seq";
        o.activityNifti = dir + "/a-folder.nii.gz";
        expectError(o, "a-folder.nii.gz");
        CHECK_FALSE(fs::exists(o.vdbSequence));
        fs::remove(o.activityNifti);
    }
    // An unwritable output folder.
    {
        PrepOptions o = baseOptions(dir + "/no/such/folder/out.bcv");
        CHECK_THROWS_WITH(runPrep(o), Catch::Contains("does not exist"));
    }
    // Bad option values name the flag.
    {
        PrepOptions o = baseOptions(dir + "/out.bcv");
        o.units = "sigma";
        expectError(o, "--units");
        o = baseOptions(dir + "/out.bcv");
        o.baseline = "first:0";
        expectError(o, "--baseline");
        o = baseOptions(dir + "/out.bcv");
        o.baseline = "rest";
        expectError(o, "--events");
        o = baseOptions(dir + "/out.bcv");
        o.skipVolumes = 125;
        expectError(o, "--skip-volumes");
    }
}

TEST_CASE("prep: NaN voxels are masked, counted and reported", "[prep]") {
    const std::string dir = test::scratchDir("prep-nan");
    NiftiHeader h = makeHeader({8, 8, 8, 12}, DataType::Float32);
    h.pixdim[4] = 2.0;
    std::vector<float> v(8 * 8 * 8 * 12);
    for (size_t i = 0; i < v.size(); ++i) v[i] = 500.0f + static_cast<float>((i * 2654435761u) % 97) * 0.1f;
    v[3 * 512 + 100] = std::nanf("");
    v[7 * 512 + 200] = INFINITY;
    std::vector<uint8_t> bytes(v.size() * 4);
    std::memcpy(bytes.data(), v.data(), bytes.size());
    writeNifti(dir + "/nan.nii", NiftiImage(h, bytes));
    PrepOptions o;
    o.func = dir + "/nan.nii";
    o.output = dir + "/nan.bcv";
    o.realign = false;  // noise has nothing to align to (test_prep_realign has a NaN in a realigned run)
    o.quiet = true;
    o.progress = false;
    o.fwhm = 0;
    o.vdb = dir + "/nan.vdb";
    const Json s = runPrep(o);
    test::verifyOutput(o.output, o.vdb);
    CHECK(s["nonfinite_voxels"].asInt() == 2);
    REQUIRE(s["warnings"].size() >= 1);
    CHECK(s["warnings"][0].asString().find("NaN/Inf") != std::string::npos);
    const auto f = BcvFile::open(o.output);
    for (int64_t t = 0; t < f->timesteps(); ++t) {
        const FloatVolume a = f->stepActivity(t);
        CHECK(a.voxels[100] == 0.0f);
        CHECK(a.voxels[200] == 0.0f);
    }
}
