// prep's inference end to end: a null run with AR(1) noise and 1/f drift stays (nearly) empty
// in both modes with the defaults, the prewhitened t has the df it claims (its null tail rate),
// --fdr / --p-threshold / --cluster-p make the map and say so in the .bcv, the permutation test
// is deterministic by seed and thread count, --stat-out and --design-out, and the bad input.
#include <tbb/global_control.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/inference.h"
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
#include "boldcast/simulate.h"
#include "test_paths.h"

using namespace boldcast;
namespace fs = std::filesystem;

namespace {

// Seed-size runs, seed 11: a null run (no activation) with AR(1) 0.4 noise and 1/f drift, the
// same noise with the default activation, and a null run with AR(1) 0.4 noise alone (per
// process: CTest runs cases as processes).
struct Runs {
    std::string null, active, nullAr;
};
const Runs& runs() {
    static const Runs r = [] {
        Runs out;
        const std::string base = test::scratchDir("prep-inference-" + std::to_string(::getpid()));
        out.null = base + "/null";
        out.active = base + "/active";
        out.nullAr = base + "/null-ar";
        fs::create_directories(out.null);
        fs::create_directories(out.active);
        fs::create_directories(out.nullAr);
        SimulateOptions o;
        o.seed = 11;
        o.ar1 = 0.4;
        o.drift1fPercent = 1.0;
        writeSimulatedRun(simulateRun(o), out.active);
        o.activationPercent = 0.0;
        writeSimulatedRun(simulateRun(o), out.null);
        o.drift1fPercent = 0.0;
        writeSimulatedRun(simulateRun(o), out.nullAr);
        return out;
    }();
    return r;
}

PrepOptions optionsFor(const std::string& dir, const std::string& out, bool events) {
    PrepOptions o;
    o.func = dir + "/func.nii.gz";
    o.structural = dir + "/struct.nii.gz";
    if (events) o.events = dir + "/events.tsv";
    o.output = out;
    o.quiet = true;
    o.progress = false;
    o.realign = false;     // a still head: realignment has tests of its own
    o.coregister = false;  // true headers
    return o;
}

std::vector<char> bytesOf(const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(f), {});
}

const Json& inferenceOf(const std::string& bcv) {
    static thread_local std::shared_ptr<const BcvFile> keep;
    keep = BcvFile::open(bcv);
    return keep->metadata()["activity"]["inference"];
}

std::string messageOf(const PrepOptions& o) {
    try {
        runPrep(o);
    } catch (const std::exception& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST_CASE("prep: a null run with AR(1) noise and 1/f drift shows at most 0.1 % of the brain, both modes", "[prep][inference]") {
    const std::string dir = test::scratchDir("prep-inference-null");
    for (bool events : {true, false}) {
        PrepOptions o = optionsFor(runs().null, dir + (events ? "/events.bcv" : "/free.bcv"), events);
        const Json s = runPrep(o);
        const double shown = s["shown_voxels"].asNumber(), brain = s["mask_voxels"].asNumber();
        INFO((events ? "events" : "design-free") << ": " << shown << " of " << brain << " voxels shown; " << s["inference"]["legend"].asString());
        CHECK(shown <= 0.001 * brain);
        CHECK(s["inference"]["method"].asString() == (events ? "t" : "power"));
    }
    // --fdr 0.05 on the null run: at most a handful of voxels, and none is a clean result, not an error.
    PrepOptions fdr = optionsFor(runs().null, dir + "/fdr.bcv", true);
    fdr.fdr = 0.05;
    const Json sf = runPrep(fdr);
    CHECK(sf["shown_voxels"].asNumber() <= 5);
    CHECK(sf["inference"]["method"].asString() == "fdr");
    if (sf["significant_voxels"].asNumber() == 0) CHECK(sf["inference"]["legend"].asString().find("(none)") != std::string::npos);
    // Without prewhitening the same run shows activation that is not there (the reason for it).
    PrepOptions ols = optionsFor(runs().null, dir + "/ols.bcv", true);
    ols.arOrder = 0;
    ols.minCluster = 1;
    PrepOptions gls = ols;
    gls.arOrder = 1;
    gls.output = dir + "/gls.bcv";
    const double olsSig = runPrep(ols)["significant_voxels"].asNumber();
    const double glsSig = runPrep(gls)["significant_voxels"].asNumber();
    INFO("voxelwise |t| > 3.1 on the null run: OLS " << olsSig << ", GLS " << glsSig);
    CHECK(olsSig > 2.0 * glsSig + 10);
}

TEST_CASE("prep: the prewhitened t of a null run has the tail its df claims", "[prep][inference]") {
    // Voxelwise, no clusters: the fraction of brain voxels with p < 0.05 (two-sided, at the file's
    // df) is 0.05 for a calibrated t. The run's noise is AR(1) alone: the 1/f drift's brain-wide
    // half would give every voxel one shared draw of its overlap with the task, so one run's voxels
    // would not sample the null. Smoothing correlates neighbours, so the count over ~40000 voxels
    // varies more than a binomial's (measured 0.059); OLS on the same run gives 0.18.
    const std::string dir = test::scratchDir("prep-inference-tail");
    PrepOptions o = optionsFor(runs().nullAr, dir + "/p.bcv", true);
    o.pThreshold = 0.05;
    o.minCluster = 1;
    o.statOut = dir + "/t.nii.gz";
    const Json s = runPrep(o);
    const NiftiImage t = readNifti(o.statOut);
    CHECK(t.header.intentCode == 3);
    const double dof = t.header.intentP[0];
    CHECK(dof == s["inference"]["df"].asNumber());
    const double cut = studentTwoSidedCut(0.05, dof);
    CHECK(s["inference"]["cut"].asNumber() == Approx(cut).epsilon(1e-9));
    uint64_t n = 0, beyond = 0;
    for (uint64_t i = 0; i < t.voxelCount(); ++i) {
        const double v = t.value(i);
        if (v == 0.0) continue;
        ++n;
        beyond += std::fabs(v) > cut;
    }
    REQUIRE(n == static_cast<uint64_t>(s["mask_voxels"].asNumber()));
    const double rate = static_cast<double>(beyond) / static_cast<double>(n);
    INFO("fraction beyond the p = 0.05 cut: " << rate);
    CHECK(rate > 0.03);
    CHECK(rate < 0.08);
    CHECK(s["significant_voxels"].asNumber() == static_cast<double>(beyond));
}

TEST_CASE("prep: --fdr, --p-threshold and --cluster-p make the map and the .bcv says which", "[prep][inference]") {
    const std::string dir = test::scratchDir("prep-inference-methods");
    PrepOptions base = optionsFor(runs().active, dir + "/t.bcv", true);
    runPrep(base);
    const Json& t = inferenceOf(base.output);
    CHECK(t["method"].asString() == "t");
    CHECK(t["cut"].asNumber() == 3.1);
    CHECK(t["prewhitening"].asString() == "AR(1)");
    CHECK(t["legend"].asString().find("|t|>3.10") != std::string::npos);

    PrepOptions fdr = base;
    fdr.fdr = 0.05;
    fdr.output = dir + "/fdr.bcv";
    const Json sf = runPrep(fdr);
    const Json& f = inferenceOf(fdr.output);
    CHECK(f["method"].asString() == "fdr");
    CHECK(f["q"].asNumber() == 0.05);
    // The BH cut's p is at most q, and its |t| is where the t distribution puts that p.
    REQUIRE(f["p"].isNumber());
    CHECK(f["p"].asNumber() <= 0.05);
    CHECK(f["cut"].asNumber() == Approx(studentTwoSidedCut(f["p"].asNumber(), f["df"].asNumber())).epsilon(1e-9));
    CHECK(sf["significant_voxels"].asNumber() > 0);

    PrepOptions pt = base;
    pt.pThreshold = 0.001;
    pt.output = dir + "/p.bcv";
    runPrep(pt);
    const Json& p = inferenceOf(pt.output);
    CHECK(p["method"].asString() == "p");
    CHECK(p["cut"].asNumber() == Approx(studentTwoSidedCut(0.001, p["df"].asNumber())).epsilon(1e-12));

    PrepOptions cl = base;
    cl.clusterP = 0.05;
    cl.permutations = 200;
    cl.output = dir + "/cluster.bcv";
    const Json sc = runPrep(cl);
    const Json& c = inferenceOf(cl.output);
    CHECK(c["method"].asString() == "cluster");
    CHECK(c["permutations"].asNumber() == 200);
    const Json& maxima = c["permutation_maxima"];
    REQUIRE(maxima.size() == 200);
    // The critical extent is the smallest k with (1 + #{null maxima >= k}) / 200 <= 0.05.
    const int64_t k = static_cast<int64_t>(c["cluster_min_voxels"].asNumber());
    const auto atLeast = [&](int64_t size) {
        int n = 0;
        for (size_t j = 1; j < maxima.size(); ++j) n += maxima[j].asNumber() >= static_cast<double>(size);
        return n;
    };
    CHECK((1.0 + atLeast(k)) / 200.0 <= 0.05);
    if (k > 1) CHECK((1.0 + atLeast(k - 1)) / 200.0 > 0.05);
    // The data's own clusters (permutation 0) are the true regions: far beyond the null's.
    CHECK(maxima[0].asNumber() > static_cast<double>(k));
    CHECK(sc["significant_voxels"].asNumber() > 0);
}

TEST_CASE("prep: the permutation test is deterministic by seed and thread count", "[prep][inference]") {
    const std::string dir = test::scratchDir("prep-inference-threads");
    PrepOptions o = optionsFor(runs().active, dir + "/a.bcv", true);
    o.clusterP = 0.05;
    o.permutations = 100;
    {
        tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
        runPrep(o);
    }
    PrepOptions two = o;
    two.output = dir + "/b.bcv";
    {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
        runPrep(two);
    }
    CHECK(bytesOf(o.output) == bytesOf(two.output));
    PrepOptions other = o;
    other.seed = 2;
    other.output = dir + "/c.bcv";
    runPrep(other);
    const Json a = inferenceOf(o.output)["permutation_maxima"];
    const Json b = inferenceOf(other.output)["permutation_maxima"];
    CHECK(a[0].asNumber() == b[0].asNumber());  // the data unflipped
    bool differs = false;
    for (size_t j = 1; j < a.size(); ++j) differs = differs || a[j].asNumber() != b[j].asNumber();
    CHECK(differs);
}

TEST_CASE("prep: --design-out writes the design as fitted", "[prep][inference]") {
    const std::string dir = test::scratchDir("prep-inference-design");
    PrepOptions o = optionsFor(runs().active, dir + "/d.bcv", true);
    o.designOut = dir + "/design.tsv";
    const Json s = runPrep(o);
    std::ifstream f(o.designOut);
    std::string header, line;
    std::getline(f, header);
    CHECK(header.rfind("task\tdrift_0\t", 0) == 0);
    CHECK(header.size() >= 9);
    CHECK(header.substr(header.size() - 9) == "\tcensored");
    size_t rows = 0;
    while (std::getline(f, line)) ++rows;
    CHECK(rows == static_cast<size_t>(s["timesteps"].asNumber()));
}

TEST_CASE("prep: bad inference options are named", "[prep][inference]") {
    const std::string dir = test::scratchDir("prep-inference-bad");
    PrepOptions o = optionsFor(runs().active, dir + "/x.bcv", true);
    PrepOptions a = o;
    a.fdr = 0.05;
    a.pThreshold = 0.01;
    CHECK(messageOf(a).find("--p-threshold and --fdr") != std::string::npos);
    PrepOptions b = o;
    b.fdr = 1.5;
    CHECK(messageOf(b).find("--fdr") != std::string::npos);
    PrepOptions c = optionsFor(runs().active, dir + "/x.bcv", false);
    c.clusterP = 0.05;
    CHECK(messageOf(c).find("--cluster-p") != std::string::npos);
    CHECK(messageOf(c).find("events mode") != std::string::npos);
    PrepOptions d = o;
    d.clusterP = 0.05;
    d.permutations = 10;
    CHECK(messageOf(d).find("--permutations") != std::string::npos);
    PrepOptions e = o;
    e.arOrder = 9;
    CHECK(messageOf(e).find("--ar-order") != std::string::npos);
    PrepOptions g = o;
    g.arFwhm = -1;
    CHECK(messageOf(g).find("--ar-fwhm") != std::string::npos);
    CHECK_FALSE(fs::exists(dir + "/x.bcv"));
}

TEST_CASE("prep: with prewhitening a censored volume's value still changes no estimate", "[prep][inference]") {
    // The realigned run with one volume spiked by +400 (and the same run with it lowered by 30),
    // that volume censored by the confounds table's displacement: GLS through its indicator
    // column gives the same activity, bit for bit, whatever the volume held.
    const std::string dir = test::scratchDir("prep-inference-censor");
    const NiftiImage run = readNifti(runs().active + "/func.nii.gz");
    const uint64_t V = static_cast<uint64_t>(run.header.dims[0] * run.header.dims[1] * run.header.dims[2]);
    const size_t T = static_cast<size_t>(run.header.dims[3]), spikeAt = 40;
    const auto withSpike = [&](float add, const std::string& path) {
        NiftiImage img = run;
        img.makeWritable();
        std::vector<float> vol(V);
        img.valuesToFloat(vol.data(), spikeAt * V, V);
        for (float& v : vol) v += add;
        img.storeValues(vol.data(), spikeAt * V, V);
        writeNifti(path, img);
    };
    // A fixed mask (the automatic one would see the spike in the run's mean): the head, where the
    // first volume exceeds a fifth of its largest value.
    {
        std::vector<float> first(V);
        run.valuesToFloat(first.data(), 0, V);
        const float top = *std::max_element(first.begin(), first.end());
        NiftiHeader h = makeHeader({run.header.dims[0], run.header.dims[1], run.header.dims[2]}, DataType::UInt8);
        setAffine(h, run.header.bestAffine(), 1, 1);
        std::vector<uint8_t> m(V);
        for (uint64_t i = 0; i < V; ++i) m[i] = first[i] > 0.2f * top;
        writeNifti(dir + "/mask.nii.gz", NiftiImage(h, m));
    }
    withSpike(400.0f, dir + "/spiked.nii.gz");
    withSpike(-30.0f, dir + "/calm.nii.gz");
    {
        std::ofstream t(dir + "/confounds.tsv");
        t << "framewise_displacement\tnoise\n";
        for (size_t s = 0; s < T; ++s) t << (s == 0 ? std::string("n/a") : s == spikeAt ? std::string("2.5") : std::string("0.1")) << "\t" << std::sin(0.37 * static_cast<double>(s)) << "\n";
    }
    const auto prep = [&](const std::string& func, const std::string& name) {
        PrepOptions o = optionsFor(runs().active, dir + "/" + name + ".bcv", true);
        o.func = func;
        o.mask = dir + "/mask.nii.gz";
        o.activityNifti = dir + "/" + name + ".nii";
        o.confounds = dir + "/confounds.tsv";
        o.confoundColumns = {"noise"};
        o.fdCensor = 0.5;
        o.tThreshold = 1e-6;
        o.minCluster = 1;
        const Json s = runPrep(o);
        REQUIRE(s["censored_volumes"].size() == 1);
        const NiftiImage a = readNifti(o.activityNifti);
        std::vector<float> v(a.header.voxelCount());
        a.valuesToFloat(v.data(), 0, v.size());
        return v;
    };
    const std::vector<float> spiked = prep(dir + "/spiked.nii.gz", "spiked"), calm = prep(dir + "/calm.nii.gz", "calm");
    CHECK(spiked == calm);
    CHECK(std::count_if(spiked.begin(), spiked.end(), [](float f) { return f != 0.0f; }) > 1000);
}
