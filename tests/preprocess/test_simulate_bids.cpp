// Tests for the simulator's head motion (the parameters, the moved raw run, the realigned
// run), the confounds computed for it, and `simulate --bids`: the dataset's files and
// names, the sidecars' inheritance, the derivatives trees, and determinism.
#include "boldcast/affine.h"
#include "boldcast/design.h"
#include "boldcast/error.h"
#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "boldcast/simulate.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "test_paths.h"

using boldcast::SimulatedConfounds;
using boldcast::Json;
using boldcast::MotionParameters;
using boldcast::NiftiImage;
using boldcast::SimulatedRun;
using boldcast::SimulateOptions;

namespace {

constexpr double kPi = 3.14159265358979323846;

SimulateOptions movingOptions() {
    SimulateOptions o;
    o.motionMm = 2.0;
    o.motionDeg = 2.0;
    return o;
}

const SimulatedRun& movingRun() {
    static const SimulatedRun run = boldcast::simulateRun(movingOptions());
    return run;
}

const SimulatedRun& stillRun() {
    static const SimulatedRun run = boldcast::simulateRun(SimulateOptions{});
    return run;
}

bool sameBytes(const NiftiImage& a, const NiftiImage& b) {
    return a.byteCount() == b.byteCount() && std::memcmp(a.bytes(), b.bytes(), a.byteCount()) == 0;
}

std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

double correlation(const std::vector<double>& a, const std::vector<double>& b) {
    const double n = static_cast<double>(a.size());
    double ma = 0, mb = 0;
    for (size_t i = 0; i < a.size(); ++i) ma += a[i], mb += b[i];
    ma /= n;
    mb /= n;
    double sab = 0, saa = 0, sbb = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        sab += (a[i] - ma) * (b[i] - mb);
        saa += (a[i] - ma) * (a[i] - ma);
        sbb += (b[i] - mb) * (b[i] - mb);
    }
    return sab / std::sqrt(saa * sbb);
}

std::vector<double> parameter(const std::vector<MotionParameters>& m, int p) {
    std::vector<double> x(m.size());
    for (size_t t = 0; t < m.size(); ++t) {
        const double v[6] = {m[t].transX, m[t].transY, m[t].transZ, m[t].rotX, m[t].rotY, m[t].rotZ};
        x[t] = v[p];
    }
    return x;
}

size_t column(const SimulatedConfounds& table, const std::string& name) {
    const auto it = std::find(table.columns.begin(), table.columns.end(), name);
    REQUIRE(it != table.columns.end());
    return static_cast<size_t>(it - table.columns.begin());
}

// The intensity-weighted centroid (world mm) of volume t's voxels above `floor`.
boldcast::Vec3 centroid(const NiftiImage& f, int64_t t, double floor) {
    const auto& d = f.header.dims;
    const size_t V = f.header.voxelsPerVolume();
    const boldcast::Mat4 A = f.header.sformAffine();
    double w = 0, sx = 0, sy = 0, sz = 0;
    for (int64_t k = 0; k < d[2]; ++k)
        for (int64_t j = 0; j < d[1]; ++j)
            for (int64_t i = 0; i < d[0]; ++i) {
                const size_t v = static_cast<size_t>(i + d[0] * (j + d[1] * k));
                int16_t x;
                std::memcpy(&x, f.bytes() + (static_cast<size_t>(t) * V + v) * 2, 2);
                if (x <= floor) continue;
                const boldcast::Vec3 p = boldcast::transformPoint(A, {static_cast<double>(i), static_cast<double>(j), static_cast<double>(k)});
                w += x;
                sx += x * p[0];
                sy += x * p[1];
                sz += x * p[2];
            }
    return {sx / w, sy / w, sz / w};
}

}  // namespace

TEST_CASE("simulate motion: the parameters reach their peaks and follow the task, not the HRF regressor", "[simulate][motion]") {
    const SimulatedRun& run = movingRun();
    REQUIRE(run.motion.size() == 126);
    double peakTrans = 0, peakRot = 0;
    for (const MotionParameters& m : run.motion) {
        peakTrans = std::max({peakTrans, std::fabs(m.transX), std::fabs(m.transY), std::fabs(m.transZ)});
        peakRot = std::max({peakRot, std::fabs(m.rotX), std::fabs(m.rotY), std::fabs(m.rotZ)});
    }
    CHECK(peakTrans == Approx(2.0).margin(1e-12));
    CHECK(peakRot == Approx(2.0 * kPi / 180.0).margin(1e-12));

    const boldcast::Design design = boldcast::buildDesign(run.events, 126, 3.0, 0, "events");
    const std::vector<double>& hrf = design.X[0];
    std::vector<double> box(126);
    for (size_t t = 0; t < 126; ++t) box[t] = design.inTask[t] ? 1.0 : 0.0;
    double strongestBox = 0;
    for (int p = 0; p < 6; ++p) {
        const std::vector<double> x = parameter(run.motion, p);
        CAPTURE(p);
        CHECK(std::fabs(correlation(x, hrf)) < 0.95);
        strongestBox = std::max(strongestBox, std::fabs(correlation(x, box)));
    }
    // Task-correlated: at least one parameter follows the blocks clearly (0.48 for seed 1).
    CHECK(strongestBox > 0.3);

    // The description carries the parameters as given.
    const Json& m = run.description["motion"];
    CHECK(m["peakTranslationMm"].asNumber() == 2.0);
    CHECK(m["parameters"]["rot_y"][17].asNumber() == run.motion[17].rotY);
    CHECK(m["parameters"]["trans_z"].size() == 126);
}

TEST_CASE("simulate motion: none leaves the run as it was, and the realigned run is the still one plus the residual terms", "[simulate][motion]") {
    SimulateOptions zero;
    zero.motionMm = 0.0;
    zero.motionDeg = 0.0;
    zero.motionEdgeFraction = 0.5;  // no motion: nothing for these to act on
    zero.motionSpinHistory = 0.5;
    const SimulatedRun still = boldcast::simulateRun(zero);
    CHECK(sameBytes(still.functional, stillRun().functional));
    CHECK(still.raw.byteCount() == 0);
    CHECK(&boldcast::acquiredRun(still) == &still.functional);
    for (const MotionParameters& p : still.motion) CHECK((p.transX == 0 && p.rotZ == 0));

    // Motion without residual terms: the realigned run is the motion-free run, bit for bit;
    // the raw run differs.
    SimulateOptions clean = movingOptions();
    clean.motionEdgeFraction = 0.0;
    clean.motionSpinHistory = 0.0;
    const SimulatedRun cleanRun = boldcast::simulateRun(clean);
    CHECK(sameBytes(cleanRun.functional, stillRun().functional));
    REQUIRE(cleanRun.raw.byteCount() == stillRun().functional.byteCount());
    CHECK_FALSE(sameBytes(cleanRun.raw, stillRun().functional));
    // With the residual terms, the realigned run differs from the still one, but little.
    CHECK_FALSE(sameBytes(movingRun().functional, stillRun().functional));
}

TEST_CASE("simulate motion: the raw run is the head moved rigidly by the parameters", "[simulate][motion]") {
    const SimulatedRun& run = movingRun();
    const NiftiImage& raw = run.raw;
    REQUIRE(raw.byteCount() > 0);
    // The volume where the head is farthest from still (largest translation norm).
    size_t far = 0;
    double farNorm = -1;
    for (size_t t = 0; t < run.motion.size(); ++t) {
        const MotionParameters& m = run.motion[t];
        const double n = std::sqrt(m.transX * m.transX + m.transY * m.transY + m.transZ * m.transZ);
        if (n > farNorm) farNorm = n, far = t;
    }
    REQUIRE(farNorm > 1.0);
    const boldcast::Vec3 still = centroid(stillRun().functional, static_cast<int64_t>(far), 300.0);
    const boldcast::Vec3 moved = centroid(raw, static_cast<int64_t>(far), 300.0);
    // Where the parameters put the still centroid: R(p - c) + c + t, R = Rz·Ry·Rx, c the grid's centre.
    const auto& d = raw.header.dims;
    const boldcast::Vec3 c = boldcast::transformPoint(raw.header.sformAffine(), {0.5 * static_cast<double>(d[0] - 1),
                                                                                 0.5 * static_cast<double>(d[1] - 1),
                                                                                 0.5 * static_cast<double>(d[2] - 1)});
    const MotionParameters& m = run.motion[far];
    const double cx = std::cos(m.rotX), sx = std::sin(m.rotX), cy = std::cos(m.rotY), sy = std::sin(m.rotY),
                 cz = std::cos(m.rotZ), sz = std::sin(m.rotZ);
    const double Rx[3][3] = {{1, 0, 0}, {0, cx, -sx}, {0, sx, cx}};
    const double Ry[3][3] = {{cy, 0, sy}, {0, 1, 0}, {-sy, 0, cy}};
    const double Rz[3][3] = {{cz, -sz, 0}, {sz, cz, 0}, {0, 0, 1}};
    double RyRx[3][3] = {}, R[3][3] = {};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) RyRx[i][j] += Ry[i][k] * Rx[k][j];
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) R[i][j] += Rz[i][k] * RyRx[k][j];
    const double t[3] = {m.transX, m.transY, m.transZ};
    for (int i = 0; i < 3; ++i) {
        double expected = c[i] + t[i];
        for (int k = 0; k < 3; ++k) expected += R[i][k] * (still[k] - c[k]);
        CAPTURE(i, still[i], moved[i], expected);
        CHECK(std::fabs(moved[i] - expected) < 0.25);
        CHECK(std::fabs(moved[i] - expected) < 0.5 * std::fabs(expected - still[i]) + 0.05);
    }
}

TEST_CASE("simulate confounds: fMRIPrep's columns, in closed form of the parameters where they are", "[simulate][motion]") {
    const SimulatedRun& run = movingRun();
    const SimulatedConfounds table = boldcast::simulatedConfounds(run);
    REQUIRE(table.rows.size() == 126);
    const char* names[6] = {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"};
    for (int p = 0; p < 6; ++p) {
        const std::vector<double> x = parameter(run.motion, p);
        const std::string n = names[p];
        const size_t c = column(table, n), cd = column(table, n + "_derivative1"), c2 = column(table, n + "_power2"),
                     cd2 = column(table, n + "_derivative1_power2");
        CHECK(std::isnan(table.rows[0][cd]));
        CHECK(std::isnan(table.rows[0][cd2]));
        for (size_t t = 0; t < 126; ++t) {
            CHECK(table.rows[t][c] == x[t]);
            CHECK(table.rows[t][c2] == x[t] * x[t]);
            if (t == 0) continue;
            const double dx = x[t] - x[t - 1];
            CHECK(table.rows[t][cd] == dx);
            CHECK(table.rows[t][cd2] == dx * dx);
        }
    }
    // Power's FD: |Δtrans| summed plus 50 mm times |Δrot| summed.
    const size_t fd = column(table, "framewise_displacement");
    CHECK(std::isnan(table.rows[0][fd]));
    for (size_t t = 1; t < 126; ++t) {
        const MotionParameters& a = run.motion[t - 1];
        const MotionParameters& b = run.motion[t];
        const double expected = std::fabs(b.transX - a.transX) + std::fabs(b.transY - a.transY) + std::fabs(b.transZ - a.transZ) +
                                50.0 * (std::fabs(b.rotX - a.rotX) + std::fabs(b.rotY - a.rotY) + std::fabs(b.rotZ - a.rotZ));
        CHECK(table.rows[t][fd] == Approx(expected).epsilon(1e-12));
    }
    // The tissue means: global_signal is the brain's mean at each volume.
    const size_t gs = column(table, "global_signal");
    const size_t V = run.functional.header.voxelsPerVolume();
    for (size_t t : {size_t(0), size_t(63)}) {
        double sum = 0;
        size_t n = 0;
        for (size_t v = 0; v < V; ++v) {
            if (run.tissue[v] == boldcast::Tissue::Outside) continue;
            int16_t x;
            std::memcpy(&x, run.functional.bytes() + (t * V + v) * 2, 2);
            sum += x;
            ++n;
        }
        CHECK(table.rows[t][gs] == Approx(sum / static_cast<double>(n)).epsilon(1e-12));
    }
    // aCompCor: six orthonormal components, in decreasing order of variance explained.
    for (int a = 0; a < 6; ++a) {
        char na[32];
        std::snprintf(na, sizeof na, "a_comp_cor_%02d", a);
        const size_t ca = column(table, na);
        for (int b = a; b < 6; ++b) {
            char nb[32];
            std::snprintf(nb, sizeof nb, "a_comp_cor_%02d", b);
            const size_t cb = column(table, nb);
            double dot = 0;
            for (size_t t = 0; t < 126; ++t) dot += table.rows[t][ca] * table.rows[t][cb];
            CHECK(dot == Approx(a == b ? 1.0 : 0.0).margin(1e-6));
        }
        if (a > 0) {
            char prev[32];
            std::snprintf(prev, sizeof prev, "a_comp_cor_%02d", a - 1);
            CHECK(table.description[prev]["VarianceExplained"].asNumber() >= table.description[na]["VarianceExplained"].asNumber());
        }
    }
    // DVARS: n/a first, then positive.
    const size_t dv = column(table, "dvars"), sdv = column(table, "std_dvars");
    CHECK(std::isnan(table.rows[0][dv]));
    CHECK(std::isnan(table.rows[0][sdv]));
    CHECK(table.rows[1][dv] > 0);
    CHECK(table.rows[1][sdv] > 0.5);
    CHECK(table.rows[1][sdv] < 2.0);

    const std::string tsv = boldcast::confoundsTsv(table);
    CHECK(tsv.rfind("global_signal\tcsf\twhite_matter\t", 0) == 0);
    std::istringstream lines(tsv);
    std::string header, first;
    std::getline(lines, header);
    std::getline(lines, first);
    CHECK(std::count(header.begin(), header.end(), '\t') == std::count(first.begin(), first.end(), '\t'));
    CHECK(first.find("\tn/a\t") != std::string::npos);
}

TEST_CASE("simulate motion: the same run and confounds at 1 and 2 threads", "[simulate][motion]") {
    SimulateOptions one = movingOptions(), two = movingOptions();
    one.threads = 1;
    two.threads = 2;
    const SimulatedRun a = boldcast::simulateRun(one);
    const SimulatedRun b = boldcast::simulateRun(two);
    CHECK(sameBytes(a.functional, movingRun().functional));
    CHECK(sameBytes(a.functional, b.functional));
    CHECK(sameBytes(a.raw, b.raw));
    CHECK(boldcast::confoundsTsv(boldcast::simulatedConfounds(a)) == boldcast::confoundsTsv(boldcast::simulatedConfounds(b)));
}

TEST_CASE("simulate --bids: two participants, two sessions, with fMRIPrep derivatives", "[simulate][bids]") {
    const std::string dir = boldcast::test::scratchDir("simulate-bids") + "/ds";
    boldcast::SimulateBidsOptions o;
    o.run = movingOptions();
    o.run.seed = 7;
    o.directory = dir;
    o.subjects = 2;
    o.sessions = 2;
    o.fmriprep = true;
    o.version = "test";
    const std::vector<std::string> written = boldcast::writeSimulatedBids(o);

    // Every file of the tree, relative to the dataset, is one the writer reported.
    std::set<std::string> files, reported;
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
        if (e.is_regular_file()) files.insert(std::filesystem::relative(e.path(), dir).string());
    for (const std::string& p : written) reported.insert(std::filesystem::relative(p, dir).string());
    CHECK(files == reported);
    std::set<std::string> expected = {"dataset_description.json", "README", "CHANGES", "participants.tsv", "participants.json",
                                      "task-motor_bold.json", "task-motor_events.json", "derivatives/truth/dataset_description.json",
                                      "derivatives/fmriprep/dataset_description.json"};
    for (const char* sub : {"sub-01", "sub-02"}) {
        const std::string s = sub;
        for (const std::string space : {"", "_space-MNI152NLin2009cAsym"})
            for (const std::string a : {"_desc-preproc_T1w.nii.gz", "_desc-preproc_T1w.json", "_desc-brain_mask.nii.gz"})
                expected.insert("derivatives/fmriprep/" + s + "/anat/" + s + space + a);
        for (const char* ses : {"ses-01", "ses-02"}) {
            const std::string rel = s + "/" + ses + "/", stem = s + "_" + ses;
            expected.insert(rel + "anat/" + stem + "_T1w.nii.gz");
            expected.insert(rel + "func/" + stem + "_task-motor_bold.nii.gz");
            expected.insert(rel + "func/" + stem + "_task-motor_events.tsv");
            if (s == "sub-01") expected.insert(rel + "func/" + stem + "_task-motor_bold.json");
            expected.insert("derivatives/truth/" + rel + "func/" + stem + "_task-motor_desc-truth_statmap.nii.gz");
            expected.insert("derivatives/truth/" + rel + "func/" + stem + "_task-motor_simulation.json");
            const std::string p = "derivatives/fmriprep/" + rel + "func/" + stem + "_task-motor_";
            for (const std::string space : {"T1w", "MNI152NLin2009cAsym"})
                for (const std::string f : {"_desc-preproc_bold.nii.gz", "_desc-preproc_bold.json", "_desc-brain_mask.nii.gz",
                                            "_desc-brain_mask.json"})
                    expected.insert(p + "space-" + space + f);
            expected.insert(p + "desc-confounds_timeseries.tsv");
            expected.insert(p + "desc-confounds_timeseries.json");
        }
    }
    CHECK(files == expected);

    // The top-level sidecar holds what every run shares; sub-01's own only adds to it.
    const Json top = Json::parse(readText(dir + "/task-motor_bold.json"), "task-motor_bold.json");
    CHECK(top["RepetitionTime"].asNumber() == 3.0);
    CHECK(top["TaskName"].asString() == "motor");
    REQUIRE(top["SliceTiming"].size() == 24);
    CHECK(top["SliceTiming"][0].asNumber() == 0.0);
    CHECK(top["SliceTiming"][2].asNumber() == 0.125);  // interleaved: even slices first, TR / 24 apart
    CHECK(top["SliceTiming"][1].asNumber() == 1.5);
    const Json own = Json::parse(readText(dir + "/sub-01/ses-02/func/sub-01_ses-02_task-motor_bold.json"), "own");
    CHECK(own.has("Instructions"));
    CHECK_FALSE(own.has("RepetitionTime"));
    const Json description = Json::parse(readText(dir + "/dataset_description.json"), "dataset_description.json");
    CHECK(description["BIDSVersion"].asString() == "1.8.0");
    CHECK(description["DatasetType"].asString() == "raw");
    const Json prep = Json::parse(readText(dir + "/derivatives/fmriprep/dataset_description.json"), "fmriprep");
    CHECK(prep["DatasetType"].asString() == "derivative");
    CHECK(prep["GeneratedBy"][0]["Name"].asString() == "boldcast simulate (fMRIPrep layout)");
    CHECK(readText(dir + "/participants.tsv") == "participant_id\tgroup\nsub-01\tsimulated\nsub-02\tsimulated\n");

    // Each run has its own seed; the raw BOLD is the moved head, the fMRIPrep one the realigned run.
    SimulateOptions r = o.run;
    r.seed = boldcast::bidsRunSeed(7, 2, 2);
    CHECK(r.seed == 108);
    const SimulatedRun run = boldcast::simulateRun(r);
    const Json sim = Json::parse(readText(dir + "/derivatives/truth/sub-02/ses-02/func/sub-02_ses-02_task-motor_simulation.json"), "sim");
    CHECK(sim["seed"].asNumber() == 108);
    const Json other = Json::parse(readText(dir + "/derivatives/truth/sub-02/ses-01/func/sub-02_ses-01_task-motor_simulation.json"), "sim");
    CHECK(other["seed"].asNumber() == 107);
    CHECK(other["motion"]["parameters"]["trans_x"] != sim["motion"]["parameters"]["trans_x"]);
    CHECK(sim["bids"]["session"].asString() == "ses-02");
    CHECK(sameBytes(boldcast::readNifti(dir + "/sub-02/ses-02/func/sub-02_ses-02_task-motor_bold.nii.gz"), run.raw));
    const std::string prepFunc = dir + "/derivatives/fmriprep/sub-02/ses-02/func/sub-02_ses-02_task-motor_";
    const NiftiImage t1wBold = boldcast::readNifti(prepFunc + "space-T1w_desc-preproc_bold.nii.gz");
    CHECK(sameBytes(t1wBold, run.functional));
    CHECK(sameBytes(boldcast::readNifti(prepFunc + "space-MNI152NLin2009cAsym_desc-preproc_bold.nii.gz"), t1wBold));
    CHECK(readText(prepFunc + "desc-confounds_timeseries.tsv") == boldcast::confoundsTsv(boldcast::simulatedConfounds(run)));
    CHECK(sameBytes(boldcast::readNifti(dir + "/sub-01/ses-01/anat/sub-01_ses-01_T1w.nii.gz"), run.structural));
    CHECK(sameBytes(boldcast::readNifti(dir + "/derivatives/fmriprep/sub-02/anat/sub-02_space-MNI152NLin2009cAsym_desc-preproc_T1w.nii.gz"),
                    run.structural));
    // The T1w's brain mask is the structural's grid, and covers the brain (about 1.4 litres on Colin27).
    const NiftiImage t1Mask = boldcast::readNifti(dir + "/derivatives/fmriprep/sub-02/anat/sub-02_desc-brain_mask.nii.gz");
    CHECK(t1Mask.header.dims[0] == run.structural.header.dims[0]);
    const double brainMl = static_cast<double>(std::count(t1Mask.bytes(), t1Mask.bytes() + t1Mask.byteCount(), uint8_t{1})) *
                           t1Mask.header.pixdim[1] * t1Mask.header.pixdim[2] * t1Mask.header.pixdim[3] / 1000.0;
    CHECK(brainMl > 1000.0);
    CHECK(brainMl < 2000.0);
    // Another session's run differs.
    CHECK_FALSE(sameBytes(boldcast::readNifti(dir + "/sub-02/ses-01/func/sub-02_ses-01_task-motor_bold.nii.gz"), run.raw));
}

TEST_CASE("simulate --bids: bad options name the flag and value", "[simulate][bids]") {
    boldcast::SimulateBidsOptions o;
    o.directory = boldcast::test::scratchDir("simulate-bids-bad") + "/ds";
    o.subjects = 0;
    CHECK_THROWS_WITH(boldcast::writeSimulatedBids(o), Catch::Contains("--subjects = 0"));
    o.subjects = 1;
    o.sessions = 100;
    CHECK_THROWS_WITH(boldcast::writeSimulatedBids(o), Catch::Contains("--sessions = 100"));
    o.sessions = 1;
    o.task = "motor_1";
    CHECK_THROWS_WITH(boldcast::writeSimulatedBids(o), Catch::Contains("--task = motor_1"));
    o.task = "motor";
    o.run.motionMm = -1;
    CHECK_THROWS_WITH(boldcast::writeSimulatedBids(o), Catch::Contains("motion = -1 mm"));
    CHECK_FALSE(std::filesystem::exists(o.directory + "/dataset_description.json"));
}
