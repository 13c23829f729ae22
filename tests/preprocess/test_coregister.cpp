// Rigid coregistration by NMI: the closed-form values of the NMI itself, the identity when the
// headers are right, the simulator's known misalignment recovered (analytic head; Colin27 when
// installed), identical results at 1 and 2 threads, bad input, and the simulator's
// --coreg-offset changing the headers by exactly the truth it records and nothing else (and in
// a BIDS dataset, fMRIPrep's outputs coregistered where the raw run's header lies).
#include <catch2/catch.hpp>

#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <vector>

#include "boldcast/coregister.h"
#include "boldcast/error.h"
#include "boldcast/realign.h"
#include "boldcast/simulate.h"
#include "test_paths.h"

namespace {

using namespace boldcast;

const double kPi = 3.14159265358979323846;
const char* kColin27 = "/usr/share/mricron/templates/ch2.nii.gz";

Grid gridOfHeader(const NiftiHeader& h) { return Grid{{h.dims[0], h.dims[1], h.dims[2]}, h.bestAffine()}; }

// The run's mean over its volumes, on its grid as the header places it.
FloatVolume meanOf(const NiftiImage& run) {
    FloatVolume mean(gridOfHeader(run.header));
    const uint64_t V = run.header.voxelsPerVolume();
    std::vector<float> vol(V);
    std::vector<double> sum(V, 0.0);
    for (int64_t t = 0; t < run.header.timepoints(); ++t) {
        run.valuesToFloat(vol.data(), static_cast<uint64_t>(t) * V, V);
        for (uint64_t v = 0; v < V; ++v) sum[v] += vol[v];
    }
    for (uint64_t v = 0; v < V; ++v) mean.voxels[v] = static_cast<float>(sum[v] / static_cast<double>(run.header.timepoints()));
    return mean;
}

FloatVolume volumeOf(const NiftiImage& image) {
    FloatVolume v(gridOfHeader(image.header));
    image.valuesToFloat(v.voxels.data(), 0, v.voxels.size());
    return v;
}

std::vector<uint8_t> maskOf(const SimulatedRun& run) {
    const NiftiImage m = functionalBrainMask(run);
    return std::vector<uint8_t>(m.bytes(), m.bytes() + m.byteCount());
}

SimulateOptions offsetOptions(const std::string& structural) {
    SimulateOptions o;
    o.structural = structural;
    o.coregOffsetMm = 6.0;
    o.coregOffsetDeg = 4.0;
    return o;
}

// How far apart two corrections are: the translation of the grid centre c and the rotation
// angle (degrees) of a⁻¹·b.
struct Apart {
    double mm = 0.0, degrees = 0.0;
};
Apart apart(const Mat4& a, const Mat4& b, const Vec3& c) {
    const Mat4 d = multiply(inverseAffine(a), b);
    const Vec3 moved = transformPoint(d, c);
    Apart out;
    out.mm = std::sqrt((moved[0] - c[0]) * (moved[0] - c[0]) + (moved[1] - c[1]) * (moved[1] - c[1]) +
                       (moved[2] - c[2]) * (moved[2] - c[2]));
    const double cosine = std::clamp((d[0][0] + d[1][1] + d[2][2] - 1.0) / 2.0, -1.0, 1.0);
    out.degrees = std::acos(cosine) * 180.0 / kPi;
    return out;
}

Vec3 centreOf(const FloatVolume& v) { return realignCentre(RealignGrid{v.grid.dims, v.grid.indexToWorld}); }

// The truth the simulator records, as a matrix.
Mat4 truthOf(const SimulatedRun& run) {
    const Json& j = run.description["coregistration"];
    const MotionParameters m{j["trans_x"].asNumber(), j["trans_y"].asNumber(), j["trans_z"].asNumber(),
                             j["rot_x"].asNumber(),   j["rot_y"].asNumber(),   j["rot_z"].asNumber()};
    const Vec3 c{j["centre_mm"][0].asNumber(), j["centre_mm"][1].asNumber(), j["centre_mm"][2].asNumber()};
    return rigidTransform(m, c);
}

const SimulatedRun& analyticOffsetRun() {
    static const SimulatedRun run = simulateRun(offsetOptions("analytic"));
    return run;
}

}  // namespace

TEST_CASE("coregister: the NMI's closed-form values", "[coregister]") {
    // 4096 values on 16 levels: with itself and negated (one-to-one bins) exactly 2.
    std::vector<float> a(4096), b(4096), independent(1 << 20), other(1 << 20);
    for (size_t i = 0; i < a.size(); ++i) {
        a[i] = static_cast<float>((i * 7) % 16);
        b[i] = -3.0f * a[i] + 11.0f;
    }
    CHECK(normalizedMutualInformation(a.data(), a.data(), a.size(), 16) == Approx(2.0).margin(1e-12));
    CHECK(normalizedMutualInformation(a.data(), b.data(), a.size(), 16) == Approx(2.0).margin(1e-12));
    // Independent uniform series: H(A, B) = H(A) + H(B) up to the finite sample's bias,
    // about (bins - 1)² / (2n) nats of mutual information here.
    uint64_t s = 12345;
    auto next = [&s] {
        s = s * 6364136223846793005ULL + 1442695040888963407ULL;
        return static_cast<float>(s >> 40) / 16777216.0f;
    };
    for (size_t i = 0; i < independent.size(); ++i) {
        independent[i] = next();
        other[i] = next();
    }
    const double nmi = normalizedMutualInformation(independent.data(), other.data(), independent.size(), 32);
    CHECK(nmi > 1.0);
    CHECK(nmi < 1.0 + 1e-3);
    // B a function of A (A's 16 levels merged in pairs, each of B's 8 in a bin of its own):
    // H(A, B) = H(A), so the NMI is 1 + H(B) / H(A) = 1 + log 8 / log 16.
    for (size_t i = 0; i < a.size(); ++i) b[i] = std::floor(a[i] / 2.0f);
    CHECK(normalizedMutualInformation(a.data(), b.data(), a.size(), 16) ==
          Approx(1.0 + std::log(8.0) / std::log(16.0)).epsilon(1e-9));
    CHECK_THROWS_WITH(normalizedMutualInformation(a.data(), b.data(), 0, 8), Catch::Contains("no values"));
}

TEST_CASE("coregister: headers that are right give the identity", "[coregister]") {
    SimulateOptions o;
    o.structural = "analytic";
    const SimulatedRun run = simulateRun(o);
    const FloatVolume mean = meanOf(run.functional);
    const CoregisterResult r = coregisterRigid(mean, maskOf(run), volumeOf(run.structural), CoregisterOptions{}, "sim");
    const Apart e = apart(r.worldCorrection, identity4(), centreOf(mean));
    INFO("error " << e.mm << " mm, " << e.degrees << " degrees; NMI " << r.nmi << " (headers " << r.nmiHeaders << ")");
    CHECK(e.mm < 0.1);
    CHECK(e.degrees < 0.1);
    CHECK(r.nmi >= r.nmiHeaders);
}

TEST_CASE("coregister: never worse than the headers: a mean with no contrast keeps them", "[coregister]") {
    // A constant functional has H(A) = 0 and H(A, B) = H(B): the NMI is 1 at every alignment,
    // nothing beats the headers, and the correction is the identity.
    const SimulatedRun& run = analyticOffsetRun();
    FloatVolume flat = meanOf(run.functional);
    std::fill(flat.voxels.begin(), flat.voxels.end(), 500.0f);
    const CoregisterResult r = coregisterRigid(flat, maskOf(run), volumeOf(run.structural), CoregisterOptions{}, "flat");
    CHECK_FALSE(r.improved);
    CHECK(r.nmiHeaders == Approx(1.0).margin(1e-12));
    CHECK(r.nmi == r.nmiHeaders);
    CHECK(r.worldCorrection == identity4());
    CHECK(r.correction.transX == 0.0);
    CHECK(r.correction.rotZ == 0.0);
}

TEST_CASE("coregister: the simulator's 6 mm / 4 degree misalignment is recovered, the same at 1 and 2 threads", "[coregister]") {
    const SimulatedRun& run = analyticOffsetRun();
    const FloatVolume mean = meanOf(run.functional);
    const FloatVolume structural = volumeOf(run.structural);
    const std::vector<uint8_t> mask = maskOf(run);
    CoregisterResult one, two;
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
        one = coregisterRigid(mean, mask, structural, CoregisterOptions{}, "sim");
    }
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
        two = coregisterRigid(mean, mask, structural, CoregisterOptions{}, "sim");
    }
    const Apart before = apart(identity4(), truthOf(run), centreOf(mean));
    const Apart e = apart(one.worldCorrection, truthOf(run), centreOf(mean));
    INFO("headers off by " << before.mm << " mm, " << before.degrees << " degrees; error " << e.mm << " mm, " << e.degrees
                           << " degrees; NMI " << one.nmi << " (headers " << one.nmiHeaders << "), " << one.evaluations
                           << " evaluations");
    CHECK(before.mm > 5.0);
    CHECK(before.degrees == Approx(4.0).margin(1e-9));
    CHECK(one.improved);
    CHECK(one.nmi > one.nmiHeaders);
    CHECK(e.mm < 0.5);
    CHECK(e.degrees < 0.5);
    CHECK(std::memcmp(&one.correction, &two.correction, sizeof one.correction) == 0);
    CHECK(one.nmi == two.nmi);
    CHECK(one.evaluations == two.evaluations);
    // The matrix is the parameters' rigid transform about the functional grid's centre.
    CHECK(maxAbsDifference(one.worldCorrection, rigidTransform(one.correction, centreOf(mean))) < 1e-12);
}

TEST_CASE("coregister: Colin27's run with a 6 mm / 4 degree misalignment", "[coregister]") {
    if (!std::filesystem::exists(kColin27)) {
        WARN("Colin27 (" << kColin27 << ") is not installed: the analytic head's case covers coregistration");
        return;
    }
    const SimulatedRun run = simulateRun(offsetOptions(kColin27));
    const FloatVolume mean = meanOf(run.functional);
    const CoregisterResult r = coregisterRigid(mean, maskOf(run), volumeOf(run.structural), CoregisterOptions{}, "colin27");
    const Apart e = apart(r.worldCorrection, truthOf(run), centreOf(mean));
    INFO("error " << e.mm << " mm, " << e.degrees << " degrees; NMI " << r.nmi << " (headers " << r.nmiHeaders << ")");
    CHECK(r.improved);
    CHECK(e.mm < 0.5);
    CHECK(e.degrees < 0.5);
}

TEST_CASE("coregister: bad input names the run", "[coregister]") {
    const SimulatedRun& run = analyticOffsetRun();
    const FloatVolume mean = meanOf(run.functional);
    const FloatVolume structural = volumeOf(run.structural);
    const std::vector<uint8_t> mask = maskOf(run);
    const std::vector<uint8_t> empty(mask.size(), 0);
    CHECK_THROWS_WITH(coregisterRigid(mean, empty, structural, CoregisterOptions{}, "run-7"),
                      Catch::Contains("coregister run-7") && Catch::Contains("the mask is empty"));
    // The functional moved a metre away: nothing overlaps.
    FloatVolume far = mean;
    far.grid.indexToWorld[0][3] += 1000.0;
    CHECK_THROWS_WITH(coregisterRigid(far, mask, structural, CoregisterOptions{}, "run-7"),
                      Catch::Contains("coregister run-7") && Catch::Contains("do not overlap"));
    // A 6 mm / 4 degree correction is beyond bounds of 1 mm / 1 degree.
    CoregisterOptions tight;
    tight.maxTranslationMm = 1.0;
    tight.maxRotationDegrees = 1.0;
    CHECK_THROWS_WITH(coregisterRigid(mean, mask, structural, tight, "run-7"),
                      Catch::Contains("coregister run-7") && Catch::Contains("beyond the bound of 1 mm / 1 degrees"));
    const std::vector<uint8_t> wrongSize(10, 1);
    CHECK_THROWS_WITH(coregisterRigid(mean, wrongSize, structural, CoregisterOptions{}, "run-7"),
                      Catch::Contains("the mask holds 10 voxels"));
    CoregisterOptions bins;
    bins.bins = 1;
    CHECK_THROWS_WITH(coregisterRigid(mean, mask, structural, bins, "run-7"), Catch::Contains("bins = 1"));
}

TEST_CASE("simulate --coreg-offset: the data are unchanged, the headers move by exactly the recorded truth", "[coregister][simulate]") {
    SimulateOptions still;
    still.structural = "analytic";
    still.motionMm = 1.0;
    still.motionDeg = 1.0;
    SimulateOptions offset = still;
    offset.coregOffsetMm = 6.0;
    offset.coregOffsetDeg = 4.0;
    const SimulatedRun a = simulateRun(still), b = simulateRun(offset);
    auto same = [](const NiftiImage& x, const NiftiImage& y) {
        return x.byteCount() == y.byteCount() && std::memcmp(x.bytes(), y.bytes(), x.byteCount()) == 0;
    };
    CHECK(same(a.functional, b.functional));
    CHECK(same(a.raw, b.raw));
    CHECK(a.truth.voxels == b.truth.voxels);
    CHECK(a.coregistration == identity4());
    CHECK_FALSE(a.description.has("coregistration"));
    // Written = C⁻¹ · true, in both forms and on the truth map; C is the description's.
    const Mat4 C = truthOf(b);
    CHECK(maxAbsDifference(C, b.coregistration) < 1e-9);
    const Mat4 written = multiply(inverseAffine(C), a.functional.header.bestAffine());
    CHECK(maxAbsDifference(b.functional.header.sformAffine(), written) < 1e-4);
    CHECK(maxAbsDifference(b.functional.header.qformAffine(), written) < 1e-4);
    CHECK(maxAbsDifference(b.raw.header.sformAffine(), written) < 1e-4);
    CHECK(maxAbsDifference(b.truth.grid.indexToWorld, b.functional.header.bestAffine()) < 1e-12);
    const Vec3 c = centreOf(b.truth);
    const Apart offBy = apart(identity4(), C, c);
    CHECK(offBy.mm == Approx(6.0).margin(1e-9));
    CHECK(offBy.degrees == Approx(4.0).margin(1e-9));
    // The motion is as the written header's world sees it: the same displacement of every voxel.
    const Vec3 ca = centreOf(a.truth);
    for (size_t t = 0; t < a.motion.size(); t += 25) {
        const Vec3 x{10.0, 20.0, 5.0};
        const Vec3 pa = transformPoint(a.functional.header.bestAffine(), x);
        const Vec3 pb = transformPoint(b.functional.header.bestAffine(), x);
        const Vec3 ma = transformPoint(rigidTransform(a.motion[t], ca), pa);
        const Vec3 mb = transformPoint(C, transformPoint(rigidTransform(b.motion[t], c), pb));
        for (int k = 0; k < 3; ++k) CHECK(mb[k] == Approx(ma[k]).margin(1e-9));
    }
    SimulateOptions bad = still;
    bad.coregOffsetDeg = 31.0;
    CHECK_THROWS_WITH(simulateRun(bad), Catch::Contains("coregOffsetDeg = 31"));
    bad.coregOffsetDeg = std::nan("");
    CHECK_THROWS_WITH(simulateRun(bad), Catch::Contains("coregOffsetDeg = nan"));
}

TEST_CASE("simulate --bids --coreg-offset: the raw run's header lies, fMRIPrep's outputs are coregistered", "[coregister][simulate][bids]") {
    const std::string dir = test::scratchDir("simulate-bids-coreg") + "/ds";
    SimulateBidsOptions o;
    o.run = offsetOptions("analytic");
    o.directory = dir;
    o.fmriprep = true;
    writeSimulatedBids(o);
    const SimulatedRun& run = analyticOffsetRun();  // the same seed: sub-01's run
    const Mat4 written = run.functional.header.sformAffine();
    const Mat4 coregistered = multiply(run.coregistration, run.functional.header.bestAffine());
    const std::string func = dir + "/sub-01/func/sub-01_task-motor_bold.nii.gz";
    const std::string prep = dir + "/derivatives/fmriprep/sub-01/func/sub-01_task-motor_space-T1w_";
    const std::string truth = dir + "/derivatives/truth/sub-01/func/sub-01_task-motor_desc-truth_statmap.nii.gz";
    CHECK(maxAbsDifference(readNiftiHeader(func).sformAffine(), written) < 1e-4);  // float32 on disk
    CHECK(maxAbsDifference(readNiftiHeader(truth).sformAffine(), written) < 1e-4);
    CHECK(maxAbsDifference(readNiftiHeader(prep + "desc-preproc_bold.nii.gz").sformAffine(), coregistered) < 1e-4);
    CHECK(maxAbsDifference(readNiftiHeader(prep + "desc-preproc_bold.nii.gz").qformAffine(), coregistered) < 1e-4);
    CHECK(maxAbsDifference(readNiftiHeader(prep + "desc-brain_mask.nii.gz").sformAffine(), coregistered) < 1e-4);
    // The true affine is the simulator's own, recorded in the description.
    const Json& t = run.description["coregistration"]["trueAffine"];
    for (size_t r = 0; r < 3; ++r)
        for (size_t c = 0; c < 4; ++c) CHECK(coregistered[r][c] == Approx(t[r][c].asNumber()).margin(1e-9));
}
