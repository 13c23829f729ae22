// Confounds: the table reader, the strategies, framewise displacement, nuisance regression,
// and prep's use of them in both modes (regression and --fd-censor), on small synthetic runs.
#include <unistd.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/confounds.h"
#include "boldcast/design.h"
#include "boldcast/error.h"
#include "boldcast/filters.h"
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
#include "run_command.h"
#include "test_paths.h"

using namespace boldcast;
namespace fs = std::filesystem;

namespace {

std::string writeText(const std::string& path, const std::string& text) {
    std::ofstream(path, std::ios::binary) << text;
    return path;
}

// A table of the given columns, one row a volume, values formatted with full precision.
std::string writeTable(const std::string& path, const std::vector<std::string>& names, const std::vector<std::vector<double>>& cols) {
    std::ostringstream s;
    s.precision(17);
    for (size_t c = 0; c < names.size(); ++c) s << (c ? "\t" : "") << names[c];
    s << "\n";
    for (size_t r = 0; r < cols[0].size(); ++r) {
        for (size_t c = 0; c < cols.size(); ++c) s << (c ? "\t" : "") << cols[c][r];
        s << "\n";
    }
    return writeText(path, s.str());
}

// Two smooth confounds no polynomial of low order explains.
double confoundA(size_t t) { return std::sin(0.37 * static_cast<double>(t)) + 0.2 * std::cos(1.1 * static_cast<double>(t)); }
double confoundB(size_t t) { return std::cos(0.23 * static_cast<double>(t)) * (t % 7 < 3 ? 1.0 : -0.5); }

// A float32 run of 6x6x4 voxels, TR 2 s, with value(voxel, volume).
const std::array<int64_t, 3> kDims = {6, 6, 4};
const int64_t kVoxels = 6 * 6 * 4;
std::string writeRun(const std::string& path, size_t T, const std::function<float(int64_t, size_t)>& value) {
    NiftiHeader h = makeHeader({kDims[0], kDims[1], kDims[2], static_cast<int64_t>(T)}, DataType::Float32);
    h.pixdim[4] = 2.0;
    std::vector<float> v(static_cast<size_t>(kVoxels) * T);
    for (size_t t = 0; t < T; ++t)
        for (int64_t i = 0; i < kVoxels; ++i) v[t * static_cast<size_t>(kVoxels) + static_cast<size_t>(i)] = value(i, t);
    std::vector<uint8_t> bytes(v.size() * 4);
    std::memcpy(bytes.data(), v.data(), bytes.size());
    writeNifti(path, NiftiImage(h, bytes));
    return path;
}

// Deterministic noise in [-1, 1).
float noise(int64_t i, size_t t) {
    uint32_t x = static_cast<uint32_t>(i) * 2654435761u ^ static_cast<uint32_t>(t) * 40503u;
    x ^= x >> 13;
    x *= 0x5bd1e995u;
    x ^= x >> 15;
    return static_cast<float>(x % 20000u) / 10000.0f - 1.0f;
}

// The options that make the activity the plain model output: no smoothing, no significance
// test, no cleanup, raw units.
PrepOptions plainOptions(const std::string& func, const std::string& out) {
    PrepOptions o;
    o.func = func;
    o.output = out;
    o.activityNifti = out + ".nii";
    o.quiet = true;
    o.progress = false;
    o.fwhm = 0;
    o.tsigma = 0;
    o.minCluster = 0;
    o.realign = false;  // closed-form series on a flat image: nothing to realign
    o.powerZ = 0;
    o.floorThreshold = 0;
    o.units = "diff";
    o.baseline = "mean";
    return o;
}

std::vector<float> activityOf(const PrepOptions& o) {
    const NiftiImage a = readNifti(o.activityNifti);
    std::vector<float> v(a.header.voxelCount());
    a.valuesToFloat(v.data(), 0, v.size());
    return v;
}

double maxAbs(const std::vector<float>& v) {
    double m = 0.0;
    for (float x : v) m = std::max(m, static_cast<double>(std::fabs(x)));
    return m;
}

}  // namespace

TEST_CASE("confounds table: n/a cells take the mean of the column's other values", "[confounds]") {
    const std::string dir = test::scratchDir("confounds-na");
    const std::string p = writeText(dir + "/c.tsv",
                                    "trans_x\ttrans_x_derivative1\tframewise_displacement\tdead\n"
                                    "0.5\tn/a\tn/a\tn/a\n"
                                    "1.5\t1\t0.25\tn/a\n"
                                    "-2\t-3.5\t0.5\tn/a\n"
                                    "4\t6\t1\tn/a\n");
    const ConfoundsTable t = readConfoundsTsv(p);
    REQUIRE(t.rows == 4);
    REQUIRE(t.names == std::vector<std::string>{"trans_x", "trans_x_derivative1", "framewise_displacement", "dead"});
    CHECK(t.columns[0] == std::vector<double>{0.5, 1.5, -2, 4});
    CHECK(t.columns[1][0] == Approx((1 - 3.5 + 6) / 3.0).epsilon(1e-15));
    CHECK(t.missing[1] == std::vector<bool>{true, false, false, false});
    CHECK(t.columns[1][1] == 1.0);
    // The framewise displacement's n/a first row is no movement, not the mean.
    CHECK(framewiseDisplacement(t) == std::vector<double>{0, 0.25, 0.5, 1});
    // A column that is all n/a is fine until a run selects it.
    CHECK(selectConfoundColumns(t, "", {"trans_x"}) == std::vector<std::string>{"trans_x"});
    CHECK_THROWS_WITH(selectConfoundColumns(t, "", {"dead"}), Catch::Contains(p) && Catch::Contains("column dead") && Catch::Contains("n/a at every row"));
}

TEST_CASE("confounds table: every malformed table is an error naming file, line, column and value", "[confounds]") {
    const std::string dir = test::scratchDir("confounds-bad");
    const auto error = [&](const std::string& name, const std::string& text) {
        const std::string p = writeText(dir + "/" + name, text);
        try {
            readConfoundsTsv(p);
        } catch (const FormatError& e) {
            CHECK(std::string(e.what()).find(p) == 0);
            return std::string(e.what());
        }
        FAIL("no error for " << name);
        return std::string();
    };
    const std::string word = error("word.tsv", "a\tb\n1\t2\n3\tabc\n");
    CHECK_THAT(word, Catch::Contains("line 3, column b") && Catch::Contains("abc") && Catch::Contains("not a number"));
    CHECK_THAT(error("inf.tsv", "a\tb\n1\tinf\n"), Catch::Contains("line 2, column b = inf") && Catch::Contains("finite"));
    CHECK_THAT(error("nan.tsv", "a\tb\n1\t2\nnan\t2\n"), Catch::Contains("line 3, column a = nan") && Catch::Contains("finite"));
    CHECK_THAT(error("trailing.tsv", "a\tb\n1\t2x\n"), Catch::Contains("line 2, column b = 2x"));
    CHECK_THAT(error("empty-cell.tsv", "a\tb\n1\t\n"), Catch::Contains("line 2, column b = (empty)"));
    CHECK_THAT(error("ragged.tsv", "a\tb\n1\t2\n3\t4\t5\n"), Catch::Contains("line 3 = 3 fields") && Catch::Contains("2 tab-separated columns"));
    CHECK_THAT(error("dup.tsv", "csf\ta\tcsf\n1\t2\t3\n"), Catch::Contains("line 1, column csf") && Catch::Contains("twice (columns 1 and 3)"));
    CHECK_THAT(error("empty.tsv", ""), Catch::Contains("empty"));
    CHECK_THAT(error("header-only.tsv", "a\tb\n"), Catch::Contains("no rows"));
    // A blank line inside the table would shift every later volume: a ragged row.
    CHECK_THAT(error("gap.tsv", "a\n1\n\n2\n"), Catch::Contains("line 3"));
    // A BOM, CRLF line ends and a trailing blank line are fine.
    const ConfoundsTable t = readConfoundsTsv(writeText(dir + "/crlf.tsv", "\xEF\xBB\xBF" "a\tb\r\n1\t2\r\n3\t4\r\n\r\n"));
    CHECK(t.rows == 2);
    CHECK(t.columns[1] == std::vector<double>{2, 4});
}

TEST_CASE("confounds: the strategies select fMRIPrep's columns, and a missing one lists close names", "[confounds]") {
    const std::string dir = test::scratchDir("confounds-strategy");
    std::vector<std::string> names = {"global_signal", "csf", "white_matter", "framewise_displacement"};
    for (const char* m : {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"})
        for (const char* s : {"", "_derivative1", "_power2", "_derivative1_power2"}) names.push_back(std::string(m) + s);
    for (int i = 0; i < 7; ++i) names.push_back("a_comp_cor_0" + std::to_string(i));
    const std::string p = writeTable(dir + "/c.tsv", names, std::vector<std::vector<double>>(names.size(), {1, 2, 4}));
    const ConfoundsTable t = readConfoundsTsv(p);
    const std::vector<std::string> motion6 = {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"};
    CHECK(strategyColumns("motion6", t) == motion6);
    CHECK(strategyColumns("motion24", t) ==
          std::vector<std::string>{"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z",
                                   "trans_x_derivative1", "trans_y_derivative1", "trans_z_derivative1", "rot_x_derivative1",
                                   "rot_y_derivative1", "rot_z_derivative1",
                                   "trans_x_power2", "trans_y_power2", "trans_z_power2", "rot_x_power2", "rot_y_power2", "rot_z_power2",
                                   "trans_x_derivative1_power2", "trans_y_derivative1_power2", "trans_z_derivative1_power2",
                                   "rot_x_derivative1_power2", "rot_y_derivative1_power2", "rot_z_derivative1_power2"});
    CHECK(strategyColumns("acompcor", t) ==
          std::vector<std::string>{"a_comp_cor_00", "a_comp_cor_01", "a_comp_cor_02", "a_comp_cor_03", "a_comp_cor_04"});
    CHECK(strategyColumns("wm-csf", t) == std::vector<std::string>{"white_matter", "csf"});
    // Strategy and named columns: the union, in order, each once.
    CHECK(selectConfoundColumns(t, "wm-csf", {"global_signal", "csf", "trans_x"}) ==
          std::vector<std::string>{"white_matter", "csf", "global_signal", "trans_x"});
    CHECK_THROWS_WITH(selectConfoundColumns(t, "", {"white_mater"}),
                      Catch::Contains(p) && Catch::Contains("column white_mater") && Catch::Contains("close: white_matter"));
    CHECK_THROWS_WITH(strategyColumns("motion12", t), Catch::Contains("--confound-strategy = motion12"));

    // Fewer components: those there are; none: an error.
    const ConfoundsTable two = readConfoundsTsv(writeTable(dir + "/two.tsv", {"a_comp_cor_00", "a_comp_cor_01", "csf"}, {{1, 2}, {3, 5}, {1, 1}}));
    CHECK(strategyColumns("acompcor", two) == std::vector<std::string>{"a_comp_cor_00", "a_comp_cor_01"});
    const ConfoundsTable none = readConfoundsTsv(writeTable(dir + "/none.tsv", {"t_comp_cor_00", "csf"}, {{1, 2}, {3, 5}}));
    CHECK_THROWS_WITH(strategyColumns("acompcor", none), Catch::Contains("none.tsv") && Catch::Contains("a_comp_cor_00"));
    // motion6 on a table without motion: the first missing column.
    CHECK_THROWS_WITH(selectConfoundColumns(none, "motion6", {}), Catch::Contains("column trans_x"));
}

TEST_CASE("confounds: framewise displacement from the six motion columns (Power 2012)", "[confounds]") {
    // Rows: rest, then 0.1 mm in x and 0.01 rad about z, then back in x and -0.2 mm in y with 0.002 rad about x.
    const std::vector<std::vector<double>> motion = {{0, 0.1, 0.0}, {0, 0, -0.2}, {0, 0, 0}, {0, 0, 0.002}, {0, 0, 0}, {0, 0.01, 0.01}};
    const std::vector<double> fd = framewiseDisplacementFromMotion(motion);
    REQUIRE(fd.size() == 3);
    CHECK(fd[0] == 0.0);
    CHECK(fd[1] == Approx(0.1 + 50 * 0.01).epsilon(1e-14));         // 0.6 mm
    CHECK(fd[2] == Approx(0.1 + 0.2 + 50 * 0.002).epsilon(1e-14));  // 0.4 mm
    // Computed from a table without the framewise_displacement column.
    const std::string dir = test::scratchDir("confounds-fd");
    const ConfoundsTable t = readConfoundsTsv(
        writeTable(dir + "/m.tsv", {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"}, motion));
    CHECK(framewiseDisplacement(t) == fd);
    const ConfoundsTable noMotion = readConfoundsTsv(writeTable(dir + "/n.tsv", {"trans_x", "csf"}, {{0, 1}, {1, 1}}));
    CHECK_THROWS_WITH(framewiseDisplacement(noMotion), Catch::Contains("column trans_y") && Catch::Contains("framewise_displacement"));
}

TEST_CASE("confounds: nuisance regression removes drift + confounds exactly, fitted over the uncensored volumes", "[confounds]") {
    const size_t T = 60;
    std::vector<std::vector<double>> r = {std::vector<double>(T), std::vector<double>(T)};
    for (size_t t = 0; t < T; ++t) {
        r[0][t] = confoundA(t);
        r[1][t] = confoundB(t);
    }
    std::vector<float> y(T);
    for (size_t t = 0; t < T; ++t) y[t] = static_cast<float>(1000.0 + 0.05 * static_cast<double>(t) + 30.0 * r[0][t] - 12.0 * r[1][t]);
    std::vector<bool> none(T, false);
    NuisanceRegressor reg(T, 1, r, {"a", "b"}, none);
    CHECK(reg.columns() == 4);
    std::vector<float> x = y;
    reg.regress(x.data());
    for (size_t t = 0; t < T; ++t) CHECK(std::fabs(x[t]) < 2e-4);  // float precision of values near 1000

    // A spike at a censored volume changes nothing elsewhere; the residual there is the spike.
    std::vector<bool> censored(T, false);
    censored[17] = true;
    NuisanceRegressor cens(T, 1, r, {"a", "b"}, censored);
    std::vector<float> spiked = y;
    spiked[17] += 400.0f;
    cens.regress(spiked.data());
    for (size_t t = 0; t < T; ++t) CHECK(std::fabs(spiked[t] - (t == 17 ? 400.0f : 0.0f)) < 2e-4);
    // Without censoring the spike spreads over the fit.
    std::vector<float> spread = y;
    spread[17] += 400.0f;
    reg.regress(spread.data());
    CHECK(std::fabs(spread[3]) > 0.5);

    // A confound that repeats the drift is named.
    std::vector<std::vector<double>> ramp = {std::vector<double>(T)};
    for (size_t t = 0; t < T; ++t) ramp[0][t] = 2.0 + 0.5 * static_cast<double>(t);
    CHECK_THROWS_WITH(NuisanceRegressor(T, 1, ramp, {"ramp"}, none), Catch::Contains("regressor ramp") && Catch::Contains("linear combination"));

    // Interpolation from the uncensored neighbours, held at the ends.
    std::vector<float> s = {9, 1, 9, 9, 4, 9, 9};
    interpolateCensored(s.data(), {true, false, true, true, false, true, true});
    CHECK(s == std::vector<float>{1, 1, 2, 3, 4, 4, 4});
}

TEST_CASE("prep --confounds: an exact combination of confounds is removed in both modes", "[confounds][prep]") {
    const std::string dir = test::scratchDir("confounds-prep-" + std::to_string(::getpid()));
    const size_t T = 48;
    std::vector<std::vector<double>> cols = {std::vector<double>(T), std::vector<double>(T)};
    for (size_t t = 0; t < T; ++t) {
        cols[0][t] = confoundA(t);
        cols[1][t] = confoundB(t);
    }
    const std::string table = writeTable(dir + "/confounds.tsv", {"csf", "white_matter"}, cols);
    // Every voxel: its own level, slope and mix of the two confounds.
    const auto nuisance = [&](int64_t i, size_t t) {
        const double di = static_cast<double>(i);
        return 800.0 + 3.0 * di + 0.02 * di * static_cast<double>(t) + (10.0 + static_cast<double>(i % 5)) * cols[0][t] -
               (4.0 + static_cast<double>(i % 3)) * cols[1][t];
    };

    SECTION("design-free: the residual is 0 to float precision") {
        const std::string func = writeRun(dir + "/free.nii", T, [&](int64_t i, size_t t) { return static_cast<float>(nuisance(i, t)); });
        PrepOptions o = plainOptions(func, dir + "/free.bcv");
        o.confounds = table;
        o.confoundStrategy = "wm-csf";
        const Json s = runPrep(o);
        CHECK(maxAbs(activityOf(o)) < 2e-3);
        CHECK(s["confound_columns"] == Json::arrayOf(std::vector<std::string>{"white_matter", "csf"}));
        // Without the confounds the activity is what they put there.
        PrepOptions plain = plainOptions(func, dir + "/free-plain.bcv");
        runPrep(plain);
        CHECK(maxAbs(activityOf(plain)) > 5.0);
        // With --highpass the confounds are filtered as the data is, and still removed.
        PrepOptions hp = o;
        hp.output = dir + "/free-hp.bcv";
        hp.activityNifti = hp.output + ".nii";
        hp.highpass = 40;
        runPrep(hp);
        CHECK(maxAbs(activityOf(hp)) < 2e-3);
    }
    SECTION("events: the fitted task signal is the task's alone") {
        const std::string events = writeText(dir + "/events.tsv", "onset\tduration\ttrial_type\n10\t16\ttask\n50\t16\ttask\n");
        const Design d = buildDesign(readEventsTsv(events), T, 2.0, 0, events);
        const auto beta = [](int64_t i) { return 5.0 + static_cast<double>(i % 4); };
        const std::string func = writeRun(dir + "/events.nii", T, [&](int64_t i, size_t t) {
            return static_cast<float>(nuisance(i, t) + beta(i) * d.X[0][t] + 0.01 * noise(i, t));
        });
        PrepOptions o = plainOptions(func, dir + "/events.bcv");
        o.events = events;
        o.polort = 1;
        o.tThreshold = 1e-6;
        o.confounds = table;
        o.confoundColumns = {"csf", "white_matter"};
        const Json s = runPrep(o);
        CHECK(s["mode"].asString() == "events");
        const std::vector<float> a = activityOf(o);
        double worst = 0.0, worstPlain = 0.0;
        PrepOptions plain = o;
        plain.output = dir + "/events-plain.bcv";
        plain.activityNifti = plain.output + ".nii";
        plain.confounds.clear();
        plain.confoundColumns.clear();
        runPrep(plain);
        const std::vector<float> ap = activityOf(plain);
        for (size_t t = 0; t < T; ++t)
            for (int64_t i = 0; i < kVoxels; ++i) {
                const double want = beta(i) * d.X[0][t];
                worst = std::max(worst, std::fabs(a[t * kVoxels + static_cast<size_t>(i)] - want));
                worstPlain = std::max(worstPlain, std::fabs(ap[t * kVoxels + static_cast<size_t>(i)] - want));
            }
        INFO("with confounds " << worst << ", without " << worstPlain);
        CHECK(worst < 0.02);       // the noise's share of the fit, 0.01 in amplitude
        CHECK(worstPlain > 0.5);   // the confounds leak into the task's beta
    }
}

TEST_CASE("prep --fd-censor: a censored volume's value changes no estimate, and the .bcv marks it", "[confounds][prep]") {
    const std::string dir = test::scratchDir("confounds-censor-" + std::to_string(::getpid()));
    const size_t T = 50, spikeAt = 21;  // acquired volume 21 = kept step 19 after --skip-volumes 2
    std::vector<std::vector<double>> cols = {std::vector<double>(T), std::vector<double>(T, 0.1)};
    for (size_t t = 0; t < T; ++t) cols[0][t] = confoundA(t);
    cols[1][spikeAt] = 1.7;
    const std::string table = writeTable(dir + "/confounds.tsv", {"csf", "framewise_displacement"}, cols);
    const std::string events = writeText(dir + "/events.tsv", "onset\tduration\ttrial_type\n14\t16\ttask\n60\t16\ttask\n");
    const auto series = [&](float spike) {
        return [&, spike](int64_t i, size_t t) {
            const double task = (t >= 10 && t < 18) || (t >= 33 && t < 41) ? 4.0 + static_cast<double>(i % 3) : 0.0;
            return static_cast<float>(900.0 + 5.0 * static_cast<double>(i) + task + 2.0 * cols[0][t] + 1.5 * noise(i, t) + (t == spikeAt ? spike : 0.0f));
        };
    };
    const std::string spiked = writeRun(dir + "/spiked.nii", T, series(600.0f));
    const std::string calm = writeRun(dir + "/calm.nii", T, series(-35.0f));
    const size_t step = spikeAt - 2;

    for (const bool glm : {false, true}) {
        DYNAMIC_SECTION((glm ? "events" : "design-free")) {
            const auto run = [&](const std::string& func, const std::string& name, double censor) {
                PrepOptions o = plainOptions(func, dir + "/" + name + (glm ? "-glm" : "-free") + ".bcv");
                o.skipVolumes = 2;
                o.confounds = table;
                o.confoundColumns = {"csf"};
                o.fdCensor = censor;
                if (glm) {
                    o.events = events;
                    o.tThreshold = 1e-6;
                    o.arOrder = 0;  // the closed form below is OLS's (test_prep_inference has GLS's censoring)
                } else {
                    o.tsigma = 1.0;  // interpolation must keep the spike out of the smoothing
                    o.baseline = "median";
                }
                const Json s = runPrep(o);
                return std::make_pair(o, s);
            };
            const auto [oa, sa] = run(spiked, "spiked", 0.5);
            const auto [ob, sb] = run(calm, "calm", 0.5);
            const auto [oc, sc] = run(spiked, "uncensored", 0.0);
            const std::vector<float> a = activityOf(oa), b = activityOf(ob), c = activityOf(oc);
            REQUIRE(a.size() == (T - 2) * kVoxels);
            // Everything estimated (baseline, noise σ, betas, t, thresholds) ignores the censored value.
            CHECK(a == b);
            CHECK(sa["default_threshold"].asNumber() == sb["default_threshold"].asNumber());
            const auto fa = BcvFile::open(oa.output), fb = BcvFile::open(ob.output), fc = BcvFile::open(oc.output);
            CHECK(fa->metadata()["activity"]["noise_sigma_median"].asNumber() == fb->metadata()["activity"]["noise_sigma_median"].asNumber());
            // ... which without censoring moves them.
            CHECK(a != c);
            CHECK(fa->metadata()["activity"]["noise_sigma_median"].asNumber() != fc->metadata()["activity"]["noise_sigma_median"].asNumber());
            if (!glm) {
                for (int64_t i = 0; i < kVoxels; ++i) CHECK(a[step * kVoxels + static_cast<size_t>(i)] == 0.0f);
            } else {
                // The closed form: OLS of the run without that volume ([task, drift, centred csf]
                // minus its row), and the fitted task signal at every step, the censored one included.
                const size_t K = 2, kept = T - K;
                std::vector<Event> ev = readEventsTsv(events);
                for (Event& e : ev) e.onset -= static_cast<double>(K) * 2.0;
                Design d = buildDesign(ev, kept, 2.0, afniPolortOrder(kept, 2.0), events);
                std::vector<double> csf(cols[0].begin() + K, cols[0].end());
                double mean = 0.0;
                for (double v : csf) mean += v / static_cast<double>(kept);
                for (double& v : csf) v -= mean;
                d.X.push_back(csf);
                Design without = d;
                without.timepoints = kept - 1;
                for (auto& col : without.X) col.erase(col.begin() + static_cast<std::ptrdiff_t>(step));
                const OlsFit fit(without);
                const auto value = series(600.0f);
                double worst = 0.0;
                for (const int64_t i : {int64_t(0), int64_t(37), kVoxels - 1}) {
                    std::vector<float> y;
                    for (size_t t = K; t < T; ++t)
                        if (t != spikeAt) y.push_back(value(i, t));
                    OlsFit::Result r;
                    fit.fit(y.data(), r);
                    for (size_t t = 0; t < kept; ++t)
                        worst = std::max(worst, std::fabs(a[t * kVoxels + static_cast<size_t>(i)] - r.beta[0] * d.X[0][t]));
                }
                CHECK(worst < 1e-4);
            }
            // The record: the censored step, every kept step's FD, the columns.
            const Json& m = fa->metadata();
            CHECK(m["activity"]["censored"] == Json::arrayOf(std::vector<int>{static_cast<int>(step)}));
            CHECK(fc->metadata()["activity"]["censored"].size() == 0);
            REQUIRE(m["motion"]["framewise_displacement"].size() == T - 2);
            CHECK(m["motion"]["framewise_displacement"][step].asNumber() == 1.7);
            CHECK(m["motion"]["framewise_displacement"][0].asNumber() == 0.1);
            CHECK(m["motion"]["fd_censor_mm"].asNumber() == 0.5);
            CHECK(fc->metadata()["motion"]["fd_censor_mm"].isNull());
            CHECK(m["motion"]["confound_columns"] == Json::arrayOf(std::vector<std::string>{"csf"}));
            CHECK(m["provenance"]["parameters"]["censored_volumes"] == m["activity"]["censored"]);
            CHECK(m["provenance"]["parameters"]["fd_censor_mm"].asNumber() == 0.5);
            CHECK(m["provenance"]["inputs"]["confounds"].asString() == table);
            CHECK(sa["censored_volumes"] == m["activity"]["censored"]);
            CHECK(sa["censored_fraction"].asNumber() == Approx(1.0 / (T - 2)));
            CHECK(sa["framewise_displacement"].size() == T - 2);
        }
    }
}

TEST_CASE("prep --confounds: bad options, lengths and columns are errors naming them", "[confounds][prep]") {
    const std::string dir = test::scratchDir("confounds-prep-bad-" + std::to_string(::getpid()));
    const size_t T = 20;
    const std::string func = writeRun(dir + "/run.nii", T, [](int64_t i, size_t t) { return 500.0f + static_cast<float>(i) + noise(i, t); });
    std::vector<double> csf(T), fd(T, 0.1);
    for (size_t t = 0; t < T; ++t) csf[t] = confoundA(t);
    const std::string table = writeTable(dir + "/c.tsv", {"csf", "framewise_displacement"}, {csf, fd});
    const auto expectError = [&](const PrepOptions& o, const std::vector<std::string>& needles) {
        try {
            runPrep(o);
            FAIL("no error");
        } catch (const Error& e) {
            for (const std::string& n : needles) CHECK_THAT(e.what(), Catch::Contains(n));
        }
        CHECK_FALSE(fs::exists(o.output));
    };
    PrepOptions base = plainOptions(func, dir + "/out.bcv");
    base.confounds = table;
    base.confoundColumns = {"csf"};

    PrepOptions o = base;
    o.confoundStrategy = "motion12";
    expectError(o, {"--confound-strategy", "motion12"});
    o = base;
    o.fdCensor = -1;
    expectError(o, {"--fd-censor", "-1"});
    o = base;
    o.fdCensor = NAN;
    expectError(o, {"--fd-censor"});
    o = base;
    o.confounds.clear();
    expectError(o, {"--confound-columns needs --confounds"});
    o.confoundColumns.clear();
    o.confoundStrategy = "motion6";
    expectError(o, {"--confound-strategy needs --confounds"});
    o.confoundStrategy.clear();
    o.fdCensor = 0.5;
    expectError(o, {"--fd-censor with --no-realign needs --confounds"});
    o = base;
    o.confoundColumns.clear();
    expectError(o, {"--confounds", "add --confound-strategy", "--confound-columns"});
    o = base;
    o.confoundColumns = {"csf", ""};
    expectError(o, {"--confound-columns", "empty"});
    // A column the table lacks.
    o = base;
    o.confoundColumns = {"cfs"};
    expectError(o, {table, "column cfs", "close: csf"});
    // One row short of the run: both counts.
    o = base;
    o.confounds = writeTable(dir + "/short.tsv", {"csf"}, {std::vector<double>(csf.begin(), csf.end() - 1)});
    expectError(o, {"short.tsv", "rows = 19", "20 volumes", func});
    // A confound that repeats another (here 2 csf + 1), in either mode.
    std::vector<double> twice(T);
    for (size_t t = 0; t < T; ++t) twice[t] = 2 * csf[t] + 1;
    o = base;
    o.confounds = writeTable(dir + "/twice.tsv", {"csf", "csf_again"}, {csf, twice});
    o.confoundColumns = {"csf", "csf_again"};
    expectError(o, {"twice.tsv", "regressor csf_again", "linear combination"});
    o.events = writeText(dir + "/events-twice.tsv", "onset\tduration\n4\t10\n");
    expectError(o, {"twice.tsv", "regressor csf_again", "linear combination"});
    // --skip-volumes does not change the count the table must have.
    o = base;
    o.skipVolumes = 3;
    o.output = dir + "/skip.bcv";
    o.activityNifti = o.output + ".nii";
    const Json s = runPrep(o);
    CHECK(s["timesteps"].asInt() == 17);
    CHECK(s["framewise_displacement"].size() == 17);
    CHECK(s["censored_fraction"].isNull());  // no --fd-censor: n/a, not 0
    fs::remove(o.output);
    // Censoring that leaves too few volumes for the model.
    o = base;
    o.fdCensor = 0.05;
    expectError(o, {"--fd-censor = 0.05", "leaves 0 of the 20 kept volumes"});
    o.events = writeText(dir + "/events.tsv", "onset\tduration\n4\t10\n");
    std::vector<double> fdMost(T, 1.0);
    for (size_t t = 0; t < 4; ++t) fdMost[t * 5] = 0.0;
    o.confounds = writeTable(dir + "/most.tsv", {"csf", "framewise_displacement"}, {csf, fdMost});
    o.fdCensor = 0.5;
    expectError(o, {"--fd-censor = 0.5", "leaves 4 of the 20", "at least its"});
}

#ifdef BOLDCAST_EXE
TEST_CASE("boldcast prep: the confound flags, --confound-columns split at commas", "[confounds][cli]") {
    const std::string dir = test::scratchDir("confounds-cli-" + std::to_string(::getpid()));
    const size_t T = 24;
    const std::string func = writeRun(dir + "/run.nii", T, [](int64_t i, size_t t) { return 500.0f + static_cast<float>(i) + noise(i, t); });
    std::vector<double> csf(T), wm(T), fd(T, 0.1);
    for (size_t t = 0; t < T; ++t) {
        csf[t] = confoundA(t);
        wm[t] = confoundB(t);
    }
    fd[7] = 0.9;
    const std::string table = writeTable(dir + "/c.tsv", {"csf", "white_matter", "framewise_displacement"}, {csf, wm, fd});
    const test::CommandResult r = test::runCommand(
        BOLDCAST_EXE, {"prep", "--func", func, "-o", dir + "/run.bcv", "--confounds", table, "--confound-columns", "white_matter,csf",
                       "--fd-censor", "0.5", "--fwhm", "0", "--no-realign", "--quiet", "--json"},
        dir);
    REQUIRE(r.code == 0);
    const Json s = Json::parse(r.out);
    CHECK(s["confound_columns"] == Json::arrayOf(std::vector<std::string>{"white_matter", "csf"}));
    CHECK(s["censored_volumes"] == Json::arrayOf(std::vector<int>{7}));
    const test::CommandResult bad = test::runCommand(
        BOLDCAST_EXE, {"prep", "--func", func, "-o", dir + "/bad.bcv", "--confounds", table, "--confound-columns", "csf,", "--quiet"}, dir);
    CHECK(bad.code != 0);
    CHECK_THAT(bad.err, Catch::Contains("--confound-columns") && Catch::Contains("empty"));
    CHECK_FALSE(fs::exists(dir + "/bad.bcv"));
}
#endif
