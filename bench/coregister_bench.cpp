// bench_coregister: coregisterRigid on a `boldcast simulate -o DIR --coreg-offset MM,DEG` run, the
// peer of bench/peers/nipy_coregister.py on the same files:
//   the functional mean (over func_raw.nii.gz when there, else func.nii.gz) to struct.nii.gz,
//   in the mask where the mean is above a fifth of its 99th percentile (the peer's too).
//
//   bench_coregister DIR [REPS]
//
// Prints one JSON line: the median seconds over REPS runs (3 unless given; the mean and the
// images' reading are not timed), the correction (simulation.json's "coregistration"
// conventions), its error against the truth (the translation of the grid centre, mm, and the
// rotation angle of C_est⁻¹·C_true, degrees), the NMI at the result and at the headers.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "boldcast/coregister.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "boldcast/realign.h"

using namespace boldcast;

namespace {

Grid gridOf(const NiftiHeader& h) { return Grid{{h.dims[0], h.dims[1], h.dims[2]}, h.bestAffine()}; }

FloatVolume meanOf(const NiftiImage& run) {
    FloatVolume mean(gridOf(run.header));
    const uint64_t V = run.header.voxelsPerVolume();
    const int64_t T = std::max<int64_t>(1, run.header.timepoints());
    std::vector<float> vol(V);
    std::vector<double> sum(V, 0.0);
    for (int64_t t = 0; t < T; ++t) {
        run.valuesToFloat(vol.data(), static_cast<uint64_t>(t) * V, V);
        for (uint64_t v = 0; v < V; ++v) sum[v] += vol[v];
    }
    for (uint64_t v = 0; v < V; ++v) mean.voxels[v] = static_cast<float>(sum[v] / static_cast<double>(T));
    return mean;
}

int run(int argc, char** argv) {
    if (argc < 2 || argc > 3) {
        std::fprintf(stderr, "usage: bench_coregister DIR [REPS]\n");
        return 2;
    }
    const std::string dir = std::string(argv[1]) + "/";
    const int reps = argc == 3 ? std::atoi(argv[2]) : 3;
    if (reps < 1) throw FormatError("REPS", "", argv[2], "must be >= 1");
    const std::string funcPath = std::filesystem::exists(dir + "func_raw.nii.gz") ? dir + "func_raw.nii.gz" : dir + "func.nii.gz";
    const FloatVolume mean = meanOf(readNifti(funcPath));
    const NiftiImage structImage = readNifti(dir + "struct.nii.gz");
    FloatVolume structural(gridOf(structImage.header));
    structImage.valuesToFloat(structural.voxels.data(), 0, structural.voxels.size());
    std::ifstream in(dir + "simulation.json");
    std::stringstream text;
    text << in.rdbuf();
    const Json sim = Json::parse(text.str());
    if (!sim.has("coregistration"))
        throw FormatError(dir + "simulation.json", "coregistration", "", "missing: simulate with --coreg-offset MM,DEG");
    const Json& truth = sim["coregistration"];

    std::vector<float> sorted = mean.voxels;
    const size_t at = static_cast<size_t>(0.99 * static_cast<double>(sorted.size() - 1));
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(at), sorted.end());
    const float floor = 0.2f * sorted[at];
    std::vector<uint8_t> mask(mean.voxels.size());
    for (size_t v = 0; v < mask.size(); ++v) mask[v] = mean.voxels[v] > floor ? 1 : 0;

    std::vector<double> seconds;
    CoregisterResult r;
    for (int i = 0; i < reps; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        r = coregisterRigid(mean, mask, structural, CoregisterOptions{}, funcPath);
        seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
    std::sort(seconds.begin(), seconds.end());

    const Vec3 c{truth["centre_mm"][0].asNumber(), truth["centre_mm"][1].asNumber(), truth["centre_mm"][2].asNumber()};
    const MotionParameters t{truth["trans_x"].asNumber(), truth["trans_y"].asNumber(), truth["trans_z"].asNumber(),
                             truth["rot_x"].asNumber(),   truth["rot_y"].asNumber(),   truth["rot_z"].asNumber()};
    const Mat4 d = multiply(inverseAffine(r.worldCorrection), rigidTransform(t, c));
    const Vec3 moved = transformPoint(d, c);
    const double errMm = std::sqrt((moved[0] - c[0]) * (moved[0] - c[0]) + (moved[1] - c[1]) * (moved[1] - c[1]) +
                                   (moved[2] - c[2]) * (moved[2] - c[2]));
    const double errDeg = std::acos(std::clamp((d[0][0] + d[1][1] + d[2][2] - 1.0) / 2.0, -1.0, 1.0)) * 180.0 / 3.14159265358979323846;

    Json out = Json::object();
    out.set("tool", "boldcast coregisterRigid");
    out.set("seconds", seconds[seconds.size() / 2]);
    out.set("reps", reps);
    Json corr = Json::object();
    const MotionParameters& m = r.correction;
    corr.set("trans_x", m.transX);
    corr.set("trans_y", m.transY);
    corr.set("trans_z", m.transZ);
    corr.set("rot_x", m.rotX);
    corr.set("rot_y", m.rotY);
    corr.set("rot_z", m.rotZ);
    out.set("correction", corr);
    out.set("error_mm", errMm);
    out.set("error_deg", errDeg);
    out.set("nmi", r.nmi);
    out.set("nmi_headers", r.nmiHeaders);
    out.set("improved", r.improved);
    out.set("evaluations", r.evaluations);
    std::printf("%s\n", out.dump().c_str());
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_coregister: %s\n", e.what());
        return 1;
    }
}
