// The `boldcast prep` pipeline (see boldcast/prep.h and docs/prep.md).
#include "boldcast/prep.h"

#include <sys/resource.h>
#include <sys/stat.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <iterator>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <filesystem>
#include <atomic>
#include <memory>

#include "boldcast/atomic_file.h"
#include "boldcast/bcv.h"
#include "boldcast/confounds.h"
#include "boldcast/coregister.h"
#include "boldcast/design.h"
#include "boldcast/error.h"
#include "boldcast/filters.h"
#include "boldcast/inference.h"
#include "boldcast/large_buffer.h"
#include "boldcast/nifti.h"
#include "boldcast/realign.h"
#include "boldcast/version.h"
#include "boldcast/vdb_io.h"
#include "counter_hash.h"
#include "scratch.h"

namespace boldcast {

namespace {

using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

double seconds(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Per-stage progress on a terminal: "prep: smoothing + temporal model  42%  ETA 3 s".
class Progress {
public:
    explicit Progress(bool enabled) : enabled_(enabled && ::isatty(2)) {}
    // The total is 1 until the stage gives its own (0 % reads the same at any total).
    void begin(const std::string& stage) {
        stage_ = stage;
        total_ = 1;
        start_ = Clock::now();
        last_ = -1;
        update(0);
    }
    void total(uint64_t n) { total_ = std::max<uint64_t>(n, 1); }
    void update(uint64_t done) {
        if (!enabled_) return;
        const int pct = static_cast<int>(100 * done / total_);
        if (pct == last_) return;
        last_ = pct;
        const double el = seconds(start_);
        const double eta = done ? el * static_cast<double>(total_ - done) / static_cast<double>(done) : 0.0;
        std::fprintf(stderr, "\rprep: %-34s %3d%%  ETA %.0f s   ", stage_.c_str(), pct, eta);
        std::fflush(stderr);
    }
    void end() {
        if (enabled_) std::fprintf(stderr, "\rprep: %-34s done in %.1f s          \n", stage_.c_str(), seconds(start_));
    }

private:
    bool enabled_;
    std::string stage_;
    uint64_t total_ = 1;
    Clock::time_point start_;
    int last_ = -1;
};

// The world-space bounding box of a grid's voxel cells (RAS+, mm).
struct WorldBox {
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
};

WorldBox worldBox(const Grid& g) {
    WorldBox box;
    for (int c = 0; c < 8; ++c) {
        const Vec3 p = {c & 1 ? static_cast<double>(g.dims[0]) - 0.5 : -0.5, c & 2 ? static_cast<double>(g.dims[1]) - 0.5 : -0.5,
                        c & 4 ? static_cast<double>(g.dims[2]) - 0.5 : -0.5};
        const Vec3 w = transformPoint(g.indexToWorld, p);
        for (int a = 0; a < 3; ++a) {
            box.lo[a] = std::min(box.lo[a], w[a]);
            box.hi[a] = std::max(box.hi[a], w[a]);
        }
    }
    return box;
}

std::string boxText(const Grid& g) {
    const WorldBox b = worldBox(g);
    char buf[200];
    std::snprintf(buf, sizeof buf, "x %.1f..%.1f, y %.1f..%.1f, z %.1f..%.1f mm", b.lo[0], b.hi[0], b.lo[1], b.hi[1], b.lo[2],
                  b.hi[2]);
    return buf;
}

bool boxesOverlap(const Grid& a, const Grid& b) {
    const WorldBox p = worldBox(a), q = worldBox(b);
    for (int k = 0; k < 3; ++k)
        if (p.hi[k] < q.lo[k] || q.hi[k] < p.lo[k]) return false;
    return true;
}

Grid gridOf(const NiftiHeader& h) {
    Grid g;
    g.dims = {h.dims[0], h.dims[1], h.dims[2]};
    g.indexToWorld = h.bestAffine();
    return g;
}

std::array<double, 3> voxelSizes(const Grid& g) {
    std::array<double, 3> v{};
    for (int c = 0; c < 3; ++c)
        v[c] = std::sqrt(g.indexToWorld[0][c] * g.indexToWorld[0][c] + g.indexToWorld[1][c] * g.indexToWorld[1][c] +
                         g.indexToWorld[2][c] * g.indexToWorld[2][c]);
    return v;
}

double percentile(std::vector<float> v, double p) {
    if (v.empty()) return 0.0;
    const size_t k = static_cast<size_t>(std::clamp(p / 100.0, 0.0, 1.0) * static_cast<double>(v.size() - 1));
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
    return v[k];
}

// Nearest-neighbour sample of `v` at a world point (0 outside).
float sampleNearest(const FloatVolume& v, const Mat4& worldToIndex, const Vec3& world) {
    const Vec3 p = transformPoint(worldToIndex, world);
    int64_t idx[3];
    for (int a = 0; a < 3; ++a) {
        idx[a] = static_cast<int64_t>(std::lround(p[a]));
        if (idx[a] < 0 || idx[a] >= v.grid.dims[a]) return 0.0f;
    }
    return v.at(idx[0], idx[1], idx[2]);
}

struct Baseline {
    enum Kind { Median, Mean, First, Rest } kind = Median;
    size_t first = 0;
};

Baseline parseBaseline(const std::string& s) {
    Baseline b;
    if (s == "median") b.kind = Baseline::Median;
    else if (s == "mean") b.kind = Baseline::Mean;
    else if (s == "rest") b.kind = Baseline::Rest;
    else if (s.rfind("first:", 0) == 0) {
        b.kind = Baseline::First;
        const std::string n = s.substr(6);
        char* end = nullptr;
        const long v = std::strtol(n.c_str(), &end, 10);
        if (n.empty() || *end || v < 1) throw FormatError("--baseline", "N", n, "first:N needs a whole number N >= 1");
        b.first = static_cast<size_t>(v);
    } else {
        throw FormatError("--baseline", "", s, "expected median, mean, first:N or rest");
    }
    return b;
}

void checkWritableTarget(const std::string& path, const char* flag) {
    if (path.empty()) return;
    fs::path p(path);
    const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
    struct stat st {};
    if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode))
        throw IoError(path, std::string(flag) + ": the folder " + dir.string() + " does not exist");
    if (::access(dir.c_str(), W_OK) != 0) throw IoError(path, std::string(flag) + ": the folder " + dir.string() + " is not writable");
}

uint64_t peakRssBytes() {
    rusage u{};
    getrusage(RUSAGE_SELF, &u);
    return static_cast<uint64_t>(u.ru_maxrss) * 1024u;
}

uint64_t fileBytes(const std::string& p) {
    std::error_code ec;
    const auto n = fs::file_size(p, ec);
    return ec ? 0 : static_cast<uint64_t>(n);
}

}  // namespace

// --realign-ref N: a whole number >= 0 (the kept volume's index).
static int64_t realignReferenceIndex(const std::string& text) {
    const bool digits = !text.empty() && text.size() <= 9 && std::all_of(text.begin(), text.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
    if (!digits) throw FormatError("--realign-ref", "", text, "expected first, mean or a kept volume's index N (0, 1, ...)");
    return std::stoll(text);
}

void validatePrepOptions(const PrepOptions& o) {
    if (o.func.empty()) throw Error("--func is required");
    if (o.output.empty()) throw Error("-o/--output (the .bcv file) is required");
    if (o.skipVolumes < 0) throw FormatError("--skip-volumes", "", toString(o.skipVolumes), "must be >= 0");
    if (o.tr < 0 || !std::isfinite(o.tr)) throw FormatError("--tr", "", toString(o.tr), "must be > 0 seconds");
    if (o.highpass < 0 || !std::isfinite(o.highpass)) throw FormatError("--highpass", "", toString(o.highpass), "must be > 0 seconds");
    if (o.highpass > 0 && o.polort >= 0) throw Error("--highpass and --polort are alternatives: give one");
    if (o.polort > 20) throw FormatError("--polort", "", toString(o.polort), "must be 0..20");
    if (o.fwhm < 0 || o.fwhm > 50 || !std::isfinite(o.fwhm)) throw FormatError("--fwhm", "", toString(o.fwhm), "must be 0..50 mm");
    if (o.tsigma < 0 || o.tsigma > 50 || !std::isfinite(o.tsigma)) throw FormatError("--tsigma", "", toString(o.tsigma), "must be 0..50 volumes");
    parseBaseline(o.baseline);
    if (o.mode != "" && o.mode != "events" && o.mode != "design-free")
        throw FormatError("--mode", "", o.mode, "expected events or design-free");
    if (o.mode == "events" && o.events.empty()) throw Error("--mode events needs --events");
    if (o.baseline == "rest" && o.events.empty()) throw Error("--baseline rest needs --events (rest = outside the task blocks)");
    if (o.units != "z" && o.units != "psc" && o.units != "diff") throw FormatError("--units", "", o.units, "expected z, psc or diff");
    if (o.minCluster < 0) throw FormatError("--min-cluster", "", toString(o.minCluster), "must be >= 0");
    if (o.powerZ < 0 || !std::isfinite(o.powerZ)) throw FormatError("--power-z", "", toString(o.powerZ), "must be >= 0 (0 turns the test off)");
    if (!(o.tThreshold > 0) || !std::isfinite(o.tThreshold)) throw FormatError("--t-threshold", "", toString(o.tThreshold), "must be > 0");
    if (o.arOrder < -1 || o.arOrder > 8) throw FormatError("--ar-order", "", toString(o.arOrder), "must be 0..8 (0: white noise), or -1 for the mode's default");
    if (o.arFwhm < 0 || o.arFwhm > 50 || !std::isfinite(o.arFwhm)) throw FormatError("--ar-fwhm", "", toString(o.arFwhm), "must be 0..50 mm");
    const auto probability = [](double v, const char* flag) {
        if (v != 0.0 && !(v > 0.0 && v < 1.0)) throw FormatError(flag, "", toString(v), "must lie in (0, 1)");
    };
    probability(o.pThreshold, "--p-threshold");
    probability(o.fdr, "--fdr");
    probability(o.clusterP, "--cluster-p");
    if (o.pThreshold > 0 && o.fdr > 0) throw Error("--p-threshold and --fdr are alternatives: give one");
    if (o.clusterP > 0 && o.fdr > 0)
        throw Error("--cluster-p and --fdr are alternatives: --cluster-p forms clusters at --t-threshold or --p-threshold");
    const bool eventsModel = o.mode == "events" || (o.mode.empty() && !o.events.empty());
    if (o.clusterP > 0 && !eventsModel)
        throw FormatError("--cluster-p", "", toString(o.clusterP), "needs events mode (the permutation flips the signs of a model's residuals)");
    if (o.permutations < 100 || o.permutations > 100000)
        throw FormatError("--permutations", "", toString(o.permutations), "must be 100..100000");
    if (!o.designOut.empty() && !eventsModel) throw Error("--design-out needs events mode (--events): design-free mode fits no design");
    if ((o.structWindowLo != 0 || o.structWindowHi != 0) && !(o.structWindowHi > o.structWindowLo))
        throw FormatError("--struct-window", "", toString(o.structWindowLo) + "," + toString(o.structWindowHi), "needs LO < HI");
    if (o.brickSize < 2 || o.brickSize > 256) throw FormatError("--brick-size", "", toString(o.brickSize), "must be 2..256");
    bcvCodecFromName(o.codec);
    if (!o.confoundStrategy.empty() && !isConfoundStrategy(o.confoundStrategy))
        throw FormatError("--confound-strategy", "", o.confoundStrategy, "expected motion6, motion24, acompcor or wm-csf");
    for (const std::string& col : o.confoundColumns)
        if (col.empty()) throw FormatError("--confound-columns", "", "", "names an empty column (two commas in a row, or one at an end)");
    if (o.fdCensor < 0 || !std::isfinite(o.fdCensor))
        throw FormatError("--fd-censor", "", toString(o.fdCensor), "must be >= 0 mm (0 turns censoring off)");
    if (o.realignRef != "first" && o.realignRef != "mean") realignReferenceIndex(o.realignRef);
    if (o.realignInterp != "linear" && o.realignInterp != "cubic")
        throw FormatError("--realign-interp", "", o.realignInterp, "expected linear or cubic");
    if (!o.motionRegressors.empty() && o.motionRegressors != "none" && o.motionRegressors != "6" && o.motionRegressors != "24")
        throw FormatError("--motion-regressors", "", o.motionRegressors, "expected none, 6 or 24");
    if (!o.realign) {
        if (!o.motionOut.empty()) throw Error("--motion-out needs realignment (it writes realignment's estimates): drop --no-realign");
        if (o.motionRegressors == "6" || o.motionRegressors == "24")
            throw Error("--motion-regressors " + o.motionRegressors + " needs realignment (its estimates are the regressors): drop --no-realign, "
                        "or take the table's with --confound-strategy motion6|motion24");
    }
    if (o.confounds.empty()) {
        if (!o.confoundColumns.empty()) throw Error("--confound-columns needs --confounds TSV (the table whose columns it names)");
        if (!o.confoundStrategy.empty()) throw Error("--confound-strategy needs --confounds TSV (the table whose columns it selects)");
        if (o.fdCensor > 0 && !o.realign)
            throw Error("--fd-censor with --no-realign needs --confounds TSV (the framewise displacement then comes from the confounds table)");
    } else if (o.confoundColumns.empty() && o.confoundStrategy.empty()) {
        throw Error("--confounds " + o.confounds +
                    " needs the regressors to remove: add --confound-strategy motion6|motion24|acompcor|wm-csf or --confound-columns a,b,...");
    }
}

namespace {

// What the stages of one run share: each stage reads what earlier ones set and
// sets its own part.
struct PrepContext {
    explicit PrepContext(const PrepOptions& options) : o(options), progress(options.progress && !options.quiet) {}

    const PrepOptions& o;
    Progress progress;
    Json stages = Json::array();
    Json warnings = Json::array();
    void warn(const std::string& w) {
        warnings.push(w);
        if (!o.quiet) std::fprintf(stderr, "boldcast: warning: %s\n", w.c_str());
    }

    // read
    NiftiImage func;
    double tr = 0.0;
    size_t K = 0;  // volumes skipped
    size_t T = 0;  // volumes kept
    Grid fgrid;
    std::array<int64_t, 3> fd{};
    uint64_t V = 0;
    FloatVolume structural;
    bool hasStruct = false;
    Design design;
    std::vector<Event> events;  // the events table's rows, onsets from the first kept volume
    bool glm = false;
    int polort = 0;

    // confounds: the chosen regressors over the kept volumes (centred), framewise
    // displacement, and the volumes --fd-censor leaves out of the estimates
    std::vector<std::string> confoundNames;
    std::vector<std::vector<double>> confoundX;
    std::vector<double> fdKept;
    std::vector<bool> censored;      // per kept volume
    std::vector<size_t> censoredSteps;
    size_t uncensored = 0;
    bool censoring() const { return uncensored < T; }

    // realign: the estimates over the kept volumes (empty without realignment), their FD, the
    // voxels some volume's moved position left the grid at (out of the mask), and the record
    std::vector<MotionParameters> motion;
    std::vector<double> motionFd;
    std::vector<MotionParameters> tableMotion;  // the confounds table's six motion columns, when it has them
    std::vector<uint8_t> realignOutside;
    std::vector<uint8_t> rawNonFinite;  // NaN/Inf in some raw volume (realignment reads the voxel's mean there)
    std::vector<float> rawMean;
    uint64_t realignOutsideCount = 0;
    std::string motionRegressorSource;  // the regressors' origin in messages: the table or "--motion-regressors"
    Json realignRecord;
    Json coregisterRecord;

    // the run's mean over the kept volumes (finite values) and the voxels with NaN/Inf in some
    // volume, as the stages after realignment see the run: computed once, for coregistration
    // and the mask
    FloatVolume runMean;
    std::vector<uint8_t> runNonFinite;

    // mask
    std::vector<uint8_t> mask;
    std::string maskSource;
    double structLo = 0.0, structHi = 0.0;
    uint64_t nonFiniteCount = 0, maskCount = 0;

    // model (smoothing, detrending, noise, baseline or the GLM), results in `scratch`
    std::array<double, 3> sigma{};
    std::unique_ptr<ScratchVolumes> scratch;
    std::vector<float> noiseUnits;  // per-voxel noise σ in the output units, for the thresholds
    std::vector<float> tmap;        // events mode: the largest |t| of the task regressors
    std::vector<float> powerMap;    // design-free: mean squared activity in noise sigmas
    Baseline baseline;
    std::vector<bool> restVolume;
    std::unique_ptr<PolynomialDetrender> detrender;
    double kernelNorm = 0.0;  // sqrt(Σk²): how temporal smoothing scales white noise
    std::unique_ptr<OlsFit> ols;                  // events mode: fitted on the uncensored volumes
    std::unique_ptr<NuisanceRegressor> nuisance;  // design-free with confounds: drift + confounds

    // inference (docs/prep.md, "Inference")
    int arOrder = 0;  // the noise model's order: --ar-order, or the mode's default (events 1, design-free 2)
    std::vector<std::vector<double>> fitX;  // events: the design over all kept volumes + an indicator a censored volume
    std::unique_ptr<ResidualAutocorrelation> arFix;  // the residual autocorrelations' bias correction
    std::vector<float> arRho;     // V × order: a voxel's noise autocorrelation ρ_1..ρ_p (events: smoothed within tissue)
    std::vector<float> voxelMean; // events, two passes: each series' mean (for psc)
    std::vector<double> arBrain;  // the brain's median ρ_1..ρ_p (the model itself in design-free mode)
    double dof = 0.0;             // events: the t's degrees of freedom
    double effectiveSamples = 0.0;  // design-free: ν of the power's null law, power ~ g·χ²(ν)
    double powerScale = 1.0;        // design-free: its g
    double noiseFactor = 1.0;     // design-free: the noise σ under the AR model over the white-noise one
    double activityScale = 1.0;   // design-free, z units: applied to the stored steps as they are written
    uint64_t glsModels = 0;       // events: AR models fitted (bins for AR(1))
    std::vector<int64_t> permutationMax;  // --cluster-p: each permutation's largest cluster (voxels)
    std::vector<float> powerZ;    // design-free, --stat-out: the power test's p as a z (events write the t map)
    Json inference;               // the .bcv's activity.inference
    uint64_t shownCount = 0;      // voxels nonzero at some step of the file

    // significance
    double noiseMedian = 0.0, floorThr = 0.0, defaultThr = 0.0, powerCut = 0.0;
    std::vector<uint8_t> significant;  // empty: every voxel passes
    uint64_t significantCount = 0;

    // write
    uint64_t keptTotal = 0;
};

// A regressor over the kept volumes made ready for the model: high-pass filtered as the data
// are with --highpass (FSL practice: it then models what is left of them), then centred.
void asNuisanceColumn(const PrepContext& c, std::vector<double>& x, std::vector<float>& col, std::vector<float>& work) {
    if (c.o.highpass > 0) {
        for (size_t t = 0; t < c.T; ++t) col[t] = static_cast<float>(x[t]);
        highpassFsl(col.data(), c.T, c.o.highpass, c.tr, work);
        for (size_t t = 0; t < c.T; ++t) x[t] = col[t];
    }
    double mean = 0.0;
    for (double v : x) mean += v;
    mean /= static_cast<double>(c.T);
    for (double& v : x) v -= mean;
}

// The confounds table's chosen columns over the kept volumes, the framewise displacement
// and the censored volumes; in events mode the regressors join the design's nuisance columns.
void readConfounds(PrepContext& c) {
    const PrepOptions& o = c.o;
    c.censored.assign(c.T, false);
    c.uncensored = c.T;
    if (o.confounds.empty()) return;
    const ConfoundsTable table = readConfoundsTsv(o.confounds);
    const size_t acquired = c.T + c.K;
    if (table.rows != acquired)
        throw FormatError(o.confounds, "rows", toString(table.rows),
                          "the table has one row a volume, but the functional run " + o.func + " has " + toString(acquired) +
                              " volumes (count before --skip-volumes)");
    c.confoundNames = selectConfoundColumns(table, o.confoundStrategy, o.confoundColumns);
    const auto dropSkipped = [&](const std::vector<double>& v) { return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(c.K), v.end()); };
    std::vector<float> col(c.T), work;
    for (const std::string& name : c.confoundNames) {
        std::vector<double> x = dropSkipped(table.columns[table.find(name)]);
        asNuisanceColumn(c, x, col, work);
        c.confoundX.push_back(std::move(x));
    }
    if (std::all_of(kMotionParameterNames.begin(), kMotionParameterNames.end(), [&](const char* n) { return table.find(n) != ConfoundsTable::npos; })) {
        std::vector<double> motionCol[6];
        for (size_t k = 0; k < 6; ++k) motionCol[k] = dropSkipped(table.columns[table.find(kMotionParameterNames[k])]);
        for (size_t t = 0; t < c.T; ++t) c.tableMotion.push_back({motionCol[0][t], motionCol[1][t], motionCol[2][t], motionCol[3][t], motionCol[4][t], motionCol[5][t]});
    }
    // Without --fd-censor a table that gives no displacement is fine: the record says null
    // (or realignment's estimate fills it in).
    if (hasFramewiseDisplacement(table)) c.fdKept = dropSkipped(framewiseDisplacement(table));
    else if (o.fdCensor > 0 && !o.realign) framewiseDisplacement(table);  // its error names what is missing
    if (c.glm)
        for (const auto& x : c.confoundX) c.design.X.push_back(x);
}

// --fd-censor over the framewise displacement: the confounds table's, else realignment's.
void censorByDisplacement(PrepContext& c) {
    const PrepOptions& o = c.o;
    if (!(o.fdCensor > 0)) return;
    if (c.fdKept.size() != c.T)
        throw FormatError("--fd-censor", "", toString(o.fdCensor), "needs a framewise displacement: realignment (not --no-realign) or a "
                                                                   "--confounds table with framewise_displacement or the six motion columns");
    for (size_t t = 0; t < c.T; ++t)
        if (c.fdKept[t] > o.fdCensor) {
            c.censored[t] = true;
            c.censoredSteps.push_back(t);
        }
    c.uncensored = c.T - c.censoredSteps.size();
}

void stageRead(PrepContext& c) {
    const PrepOptions& o = c.o;
    c.func = readNifti(o.func);
    const NiftiHeader& fh = c.func.header;
    if (fh.ndim < 4 || fh.dims[3] < 2)
        throw FormatError(o.func, "dim[4]", fh.ndim < 4 ? "absent" : toString(fh.dims[3]), "prep needs a 4D run with at least 2 volumes");
    for (int i = 4; i < fh.ndim; ++i)
        if (fh.dims[i] != 1) throw FormatError(o.func, "dim[" + toString(i + 1) + "]", toString(fh.dims[i]), "5D+ runs are not supported");
    if (isColour(fh.datatype) || isComplex(fh.datatype))
        throw FormatError(o.func, "datatype", dataTypeName(fh.datatype), "prep needs scalar voxels");
    c.tr = o.tr;
    if (c.tr == 0) {
        c.tr = fh.trSeconds();
        if (!(c.tr > 0)) throw FormatError(o.func, "pixdim[4]", toString(fh.pixdim[4]), "no usable TR in the header: give --tr SECONDS");
    }
    const size_t totalT = static_cast<size_t>(fh.dims[3]);
    if (static_cast<size_t>(o.skipVolumes) + 2 > totalT)
        throw FormatError("--skip-volumes", "", toString(o.skipVolumes), "leaves fewer than 2 of the " + toString(totalT) + " volumes");
    c.K = static_cast<size_t>(o.skipVolumes);
    c.T = totalT - c.K;
    c.fgrid = gridOf(fh);
    c.fd = c.fgrid.dims;
    c.V = c.fgrid.voxelCount();

    if (!o.structural.empty()) {
        const NiftiImage s = readNifti(o.structural);
        if (isColour(s.header.datatype)) throw FormatError(o.structural, "datatype", dataTypeName(s.header.datatype), "a structural volume must be scalar");
        c.structural = FloatVolume(gridOf(s.header));
        s.valuesToFloat(c.structural.voxels.data(), 0, c.structural.voxels.size());
        size_t bad = 0;
        for (float& v : c.structural.voxels)
            if (!std::isfinite(v)) {
                v = 0.0f;
                ++bad;
            }
        if (bad) c.warn(o.structural + ": " + toString(bad) + " non-finite voxels set to 0");
        c.hasStruct = true;
        if (!boxesOverlap(c.structural.grid, c.fgrid))
            throw FormatError(o.structural, "affine", "", "the structural (" + boxText(c.structural.grid) +
                                                              ") and the functional run " + o.func + " (" + boxText(c.fgrid) +
                                                              ") do not overlap in world space");
    }
    c.glm = o.mode == "events" || (o.mode.empty() && !o.events.empty());
    c.polort = o.polort >= 0 ? o.polort : afniPolortOrder(c.T, c.tr);
    if (!o.events.empty()) {
        std::vector<Event> events = readEventsTsv(o.events);
        // Onsets are from the start of the run as acquired; the kept run starts K volumes later.
        for (Event& e : events) e.onset -= static_cast<double>(c.K) * c.tr;
        c.design = buildDesign(events, c.T, c.tr, o.highpass > 0 ? 0 : c.polort, o.events);
        for (const auto& w : c.design.warnings) c.warn(o.events + ": " + w);
        c.events = std::move(events);
    }
    readConfounds(c);
    if (!o.realign) censorByDisplacement(c);  // else after realignment, which may give the displacement
}

// FSL FEAT's head rule: a mean above 10 % of its robust (98th percentile) maximum.
float headCut(const std::vector<float>& mean) { return static_cast<float>(0.1 * percentile(mean, 98.0)); }

// The (realigned) run's mean and its non-finite voxels, read once.
void computeRunMean(PrepContext& c) {
    if (!c.runMean.voxels.empty()) return;
    const uint64_t V = c.V;
    c.progress.total(c.T);
    std::vector<double> acc(V, 0.0);
    c.runNonFinite.assign(V, 0);
    std::vector<float> vol(V);
    for (size_t t = 0; t < c.T; ++t) {
        c.func.valuesToFloat(vol.data(), (t + c.K) * V, V);
        for (uint64_t i = 0; i < V; ++i) {
            if (!std::isfinite(vol[i])) c.runNonFinite[i] = 1;
            else acc[i] += vol[i];
        }
        c.progress.update(t);
    }
    for (uint64_t i = 0; i < c.rawNonFinite.size(); ++i) c.runNonFinite[i] |= c.rawNonFinite[i];
    c.runMean = FloatVolume(c.fgrid);
    for (uint64_t i = 0; i < V; ++i) c.runMean.voxels[i] = static_cast<float>(acc[i] / static_cast<double>(c.T));
}

RealignOptions realignOptionsOf(const PrepContext& c) {
    const PrepOptions& o = c.o;
    RealignOptions r;
    r.interpolation = o.realignInterp == "cubic" ? RealignInterpolation::Cubic : RealignInterpolation::Linear;
    if (o.realignRef == "first") {
        r.reference = RealignReference::First;
    } else if (o.realignRef == "mean") {
        r.reference = RealignReference::Mean;
    } else {
        r.reference = RealignReference::Volume;
        r.referenceVolume = realignReferenceIndex(o.realignRef);
        if (static_cast<size_t>(r.referenceVolume) >= c.T)
            throw FormatError("--realign-ref", "", o.realignRef, "is not one of the " + toString(c.T) + " kept volumes 0.." + toString(c.T - 1));
    }
    return r;
}

// The points the fit weighs: a given mask on the functional grid, else the head in the raw mean
// (FEAT's 10 % of the 98th percentile), which keeps the edges the fit needs.
// Also finds the voxels with NaN/Inf in some volume (out of the fit; read as their mean).
std::vector<uint8_t> realignMask(PrepContext& c) {
    const uint64_t V = c.V;
    std::vector<double> acc(V, 0.0);
    std::vector<uint32_t> finite(V, 0);
    std::vector<float> vol(V);
    for (size_t t = 0; t < c.T; ++t) {
        c.func.valuesToFloat(vol.data(), (t + c.K) * V, V);
        for (uint64_t i = 0; i < V; ++i)
            if (std::isfinite(vol[i])) {
                acc[i] += vol[i];
                ++finite[i];
            }
    }
    c.rawMean.assign(V, 0.0f);
    c.rawNonFinite.assign(V, 0);
    for (uint64_t i = 0; i < V; ++i) {
        if (finite[i]) c.rawMean[i] = static_cast<float>(acc[i] / finite[i]);
        c.rawNonFinite[i] = finite[i] < c.T;
    }
    std::vector<uint8_t> m(V, 0);
    bool given = false;
    if (!c.o.mask.empty()) {
        const NiftiImage g = readNifti(c.o.mask);
        if (gridOf(g.header).dims == c.fd) {
            g.valuesToFloat(vol.data(), 0, V);
            for (uint64_t i = 0; i < V; ++i) m[i] = vol[i] != 0.0f;
            given = true;
        }
    }
    if (!given) {
        const float cut = headCut(c.rawMean);
        for (uint64_t i = 0; i < V; ++i) m[i] = c.rawMean[i] > cut;
    }
    for (uint64_t i = 0; i < V; ++i)
        if (c.rawNonFinite[i]) m[i] = 0;
    return m;
}

// Rigid realignment (docs/prep.md, "Realignment and coregistration"): the kept volumes'
// motion estimated against the reference, then each volume resampled through its estimate once,
// back into the run as it is stored (rounded for integer data: at int16 that is ±0.5 of a unit).
// Every later stage reads the realigned run. Volumes are independent, so both steps run in
// parallel and give the same bytes at any thread count.
void stageRealign(PrepContext& c) {
    const PrepOptions& o = c.o;
    const uint64_t V = c.V;
    if (c.T < 3)
        throw FormatError(o.func, "dim[4]", toString(c.T + c.K) + (c.K ? " (" + toString(c.T) + " kept)" : std::string()),
                          "realignment needs at least 3 volumes; give --no-realign for a run this short");
    RealignGrid g;
    g.dims = c.fd;
    g.affine = c.fgrid.indexToWorld;
    const RealignOptions ro = realignOptionsOf(c);
    const std::vector<uint8_t> fitMask = realignMask(c);
    const uint64_t fitVoxels = static_cast<uint64_t>(std::count(fitMask.begin(), fitMask.end(), uint8_t(1)));
    if (fitVoxels == 0) throw FormatError(o.mask.empty() ? o.func : o.mask, "mask", "0 voxels", "realignment has no voxels to fit");
    const size_t K = c.K;
    const bool anyNonFinite = std::find(c.rawNonFinite.begin(), c.rawNonFinite.end(), uint8_t(1)) != c.rawNonFinite.end();
    // A NaN would spread through every interpolation that touches it; the mask leaves the voxel out later.
    const auto readVolume = [&](size_t t, float* out) {
        c.func.valuesToFloat(out, (t + K) * V, V);
        if (anyNonFinite)
            for (uint64_t i = 0; i < V; ++i)
                if (!std::isfinite(out[i])) out[i] = c.rawMean[i];
    };
    RealignResult r;
    try {
        r = realignRun([&](int64_t t, float* out) { readVolume(static_cast<size_t>(t), out); }, static_cast<int64_t>(c.T), g,
                       fitMask.data(), ro);
    } catch (const std::exception& e) {
        // The engine names the volume (0 = the first kept one); the file and the way out go with it.
        throw Error(o.func + ": " + e.what() + (K ? " (volumes counted from the first kept one, after --skip-volumes " + toString(K) + ")" : std::string()) +
                    "; if the run is already realigned, give --no-realign");
    }
    c.func.makeWritable();
    tbb::enumerable_thread_specific<std::vector<uint8_t>> outsideLocal([&] { return std::vector<uint8_t>(V, 0); });
    std::atomic<uint64_t> clamped{0};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, c.T, 1), [&](const tbb::blocked_range<size_t>& range) {
        std::vector<float> in(V), out(V);
        std::vector<uint8_t>& outside = outsideLocal.local();
        for (size_t t = range.begin(); t != range.end(); ++t) {
            const uint64_t first = (t + K) * V;
            readVolume(t, in.data());
            resampleRigid(in.data(), g, r.motion[t], ro.interpolation, out.data(), outside.data());
            clamped += c.func.storeValues(out.data(), first, V);
        }
    });
    c.realignOutside.assign(V, 0);
    for (const std::vector<uint8_t>& part : outsideLocal)
        for (uint64_t i = 0; i < V; ++i) c.realignOutside[i] |= part[i];
    c.realignOutsideCount = static_cast<uint64_t>(std::count(c.realignOutside.begin(), c.realignOutside.end(), uint8_t(1)));
    if (clamped > 0)
        c.warn(o.func + ": realignment's interpolation put " + toString(clamped.load()) + " values outside the range of the stored type " +
               dataTypeName(c.func.header.datatype) + "; they hold its nearest limit");
    c.motion = r.motion;
    c.motionFd = r.framewiseDisplacement;
    // The table's FD, when it has one, is what the user gave; else the estimates'.
    if (c.fdKept.empty()) c.fdKept = c.motionFd;

    double maxT = 0.0, maxR = 0.0, sumIt = 0.0;
    int maxIt = 0;
    for (size_t t = 0; t < c.T; ++t) {
        const MotionParameters& m = r.motion[t];
        maxT = std::max({maxT, std::fabs(m.transX), std::fabs(m.transY), std::fabs(m.transZ)});
        maxR = std::max({maxR, std::fabs(m.rotX), std::fabs(m.rotY), std::fabs(m.rotZ)});
        sumIt += r.fits[t].iterations;
        maxIt = std::max(maxIt, r.fits[t].iterations);
    }
    Json rec = Json::object();
    rec.set("reference", o.realignRef);
    rec.set("interpolation", o.realignInterp);
    rec.set("fit_voxels", static_cast<unsigned long long>(fitVoxels));
    rec.set("fit_mask", o.mask.empty() ? "head in the raw mean (> 10% of its 98th percentile)" : "--mask");
    rec.set("max_translation_mm", maxT);
    rec.set("max_rotation_degrees", maxR * 180.0 / 3.14159265358979323846);
    rec.set("mean_iterations", sumIt / static_cast<double>(c.T));
    rec.set("max_iterations", maxIt);
    rec.set("outside_voxels", static_cast<unsigned long long>(c.realignOutsideCount));
    c.realignRecord = rec;

    // The estimates as GLM (or nuisance) regressors, centred as the table's columns are.
    const std::string& mr = o.motionRegressors;
    const int count = mr == "6" ? 6 : mr == "24" ? 24 : mr == "none" ? 0 : (c.glm ? 6 : 0);
    if (count > 0) {
        MotionRegressors reg = motionRegressors(c.motion, count);
        std::vector<float> col(c.T), work;
        for (size_t k = 0; k < reg.names.size(); ++k) {
            if (std::find(c.confoundNames.begin(), c.confoundNames.end(), reg.names[k]) != c.confoundNames.end())
                throw FormatError(o.confounds, reg.names[k], "", "is chosen from the table and also comes from realignment (--motion-regressors " +
                                                                  std::to_string(count) + "): give one, e.g. --motion-regressors none");
            std::vector<double> x = std::move(reg.columns[k]);
            asNuisanceColumn(c, x, col, work);
            if (c.glm) c.design.X.push_back(x);
            c.confoundNames.push_back("realign:" + reg.names[k]);
            c.confoundX.push_back(std::move(x));
        }
    }
    censorByDisplacement(c);
}

// Coregistration (docs/prep.md, "Coregistration"): the functional mean (realigned) to the
// structural by normalized mutual information. The correction composes with the functional
// affine, which every later stage and writer reads; the data are not resampled. Never worse
// than the headers: without a gain in NMI the headers stand.
void stageCoregister(PrepContext& c) {
    const PrepOptions& o = c.o;
    const uint64_t V = c.V;
    computeRunMean(c);
    const FloatVolume& mean = c.runMean;
    const float cut = headCut(mean.voxels);
    std::vector<uint8_t> mask(V, 0);
    for (uint64_t i = 0; i < V; ++i) mask[i] = mean.voxels[i] > cut && !c.runNonFinite[i];
    const CoregisterResult r = coregisterRigid(mean, mask, c.structural, CoregisterOptions{}, o.func);
    const Mat4 before = c.fgrid.indexToWorld;
    c.fgrid.indexToWorld = multiply(r.worldCorrection, before);
    Json corr = Json::object();
    const std::array<double, 6> v = motionValues(r.correction);
    for (size_t k = 0; k < 6; ++k) corr.set(kMotionParameterNames[k], v[k]);
    const auto rows = [](const Mat4& a) {
        Json out = Json::array();
        for (int row = 0; row < 4; ++row) out.push(Json::arrayOf(std::vector<double>(a[row].begin(), a[row].end())));
        return out;
    };
    Json rec = Json::object();
    rec.set("method", "normalized mutual information, functional mean -> structural, rigid");
    rec.set("improved", r.improved);
    rec.set("correction", corr);
    rec.set("nmi", r.nmi);
    rec.set("nmi_headers", r.nmiHeaders);
    rec.set("evaluations", r.evaluations);
    rec.set("affine_headers", rows(before));
    rec.set("affine", rows(c.fgrid.indexToWorld));
    c.coregisterRecord = rec;
    if (!r.improved) c.warn(o.func + ": coregistration to " + o.structural + " found no better alignment than the headers'; they stand");
}

// The structural display window: given, or the robust 0.5 % / 99.5 % percentiles of its nonzero voxels.
void structuralWindow(PrepContext& c) {
    c.structLo = c.o.structWindowLo;
    c.structHi = c.o.structWindowHi;
    if (!c.hasStruct || c.structLo != 0 || c.structHi != 0) return;
    std::vector<float> nz;
    nz.reserve(c.structural.voxels.size());
    for (float v : c.structural.voxels)
        if (v != 0.0f) nz.push_back(v);
    if (!nz.empty()) {
        // Both percentiles from one copy: the high one lies in the partition above the low one.
        const auto at = [&](double p) { return static_cast<std::ptrdiff_t>(p / 100.0 * static_cast<double>(nz.size() - 1)); };
        std::nth_element(nz.begin(), nz.begin() + at(0.5), nz.end());
        c.structLo = nz[static_cast<size_t>(at(0.5))];
        std::nth_element(nz.begin() + at(0.5), nz.begin() + at(99.5), nz.end());
        c.structHi = nz[static_cast<size_t>(at(99.5))];
    }
    if (!(c.structHi > c.structLo)) c.structHi = c.structLo + 1.0;
}

// A mask given with --mask, on the functional grid or (nearest neighbour) the structural one.
void givenMask(PrepContext& c) {
    const PrepOptions& o = c.o;
    const std::array<int64_t, 3>& fd = c.fd;
    const NiftiImage m = readNifti(o.mask);
    const Grid mg = gridOf(m.header);
    FloatVolume mv(mg);
    m.valuesToFloat(mv.voxels.data(), 0, mv.voxels.size());
    if (mg.dims == fd) {
        for (uint64_t i = 0; i < c.V; ++i) c.mask[i] = mv.voxels[i] != 0.0f;
        c.maskSource = "given (functional grid)";
    } else if (c.hasStruct && mg.dims == c.structural.grid.dims) {
        const Mat4 w2i = inverseAffine(mg.indexToWorld);
        for (int64_t k = 0; k < fd[2]; ++k)
            for (int64_t j = 0; j < fd[1]; ++j)
                for (int64_t i = 0; i < fd[0]; ++i) {
                    const Vec3 w = transformPoint(c.fgrid.indexToWorld, {double(i), double(j), double(k)});
                    c.mask[c.fgrid.index(i, j, k)] = sampleNearest(mv, w2i, w) != 0.0f;
                }
        c.maskSource = "given (structural grid, nearest neighbour)";
    } else {
        throw FormatError(o.mask, "dim", toString(mg.dims[0]) + "x" + toString(mg.dims[1]) + "x" + toString(mg.dims[2]),
                          "matches neither the functional grid " + toString(fd[0]) + "x" + toString(fd[1]) + "x" +
                              toString(fd[2]) + (c.hasStruct ? " nor the structural grid" : ""));
    }
}

// FSL FEAT's rule: 10 % of the robust (98th percentile) mean intensity; with a
// structural, the voxel must also lie inside the head there.
void automaticMask(PrepContext& c, const FloatVolume& meanVol) {
    const std::array<int64_t, 3>& fd = c.fd;
    const float cut = headCut(meanVol.voxels);
    const Mat4 s2i = c.hasStruct ? inverseAffine(c.structural.grid.indexToWorld) : identity4();
    const float structCut = static_cast<float>(c.structLo + 0.1 * (c.structHi - c.structLo));
    for (int64_t k = 0; k < fd[2]; ++k)
        for (int64_t j = 0; j < fd[1]; ++j)
            for (int64_t i = 0; i < fd[0]; ++i) {
                const uint64_t n = c.fgrid.index(i, j, k);
                bool in = meanVol.voxels[n] > cut;
                if (in && c.hasStruct) {
                    const Vec3 w = transformPoint(c.fgrid.indexToWorld, {double(i), double(j), double(k)});
                    in = sampleNearest(c.structural, s2i, w) > structCut;
                }
                c.mask[n] = in;
            }
    c.maskSource = c.hasStruct ? "auto (functional mean > 10% of its 98th percentile, inside the structural head)"
                               : "auto (functional mean > 10% of its 98th percentile)";
}

// The mean volume and the voxels with NaN/Inf in some volume, then the brain mask without them.
void stageMask(PrepContext& c) {
    const PrepOptions& o = c.o;
    const uint64_t V = c.V;
    computeRunMean(c);
    const FloatVolume& meanVol = c.runMean;
    const std::vector<uint8_t>& nonFinite = c.runNonFinite;
    c.nonFiniteCount = static_cast<uint64_t>(std::count(nonFinite.begin(), nonFinite.end(), uint8_t(1)));
    if (c.nonFiniteCount) c.warn(o.func + ": " + toString(c.nonFiniteCount) + " voxels have NaN/Inf values in some volume; they are masked out");

    c.mask.assign(V, 0);
    structuralWindow(c);
    if (!o.mask.empty()) givenMask(c);
    else automaticMask(c, meanVol);
    for (uint64_t i = 0; i < V; ++i)
        if (nonFinite[i]) c.mask[i] = 0;
    // A voxel some volume's moved position left the grid at has no data there (SPM's rule).
    uint64_t uncovered = 0;
    for (uint64_t i = 0; i < c.realignOutside.size(); ++i)
        if (c.realignOutside[i] && c.mask[i]) {
            c.mask[i] = 0;
            ++uncovered;
        }
    c.maskCount = static_cast<uint64_t>(std::count(c.mask.begin(), c.mask.end(), uint8_t(1)));
    if (c.maskCount == 0)
        throw FormatError(o.mask.empty() ? o.func : o.mask, "mask", "0 voxels",
                          uncovered ? "the brain mask is empty after realignment: its " + toString(uncovered) +
                                          " voxels left the grid in some volume (the motion is larger than the field of view allows)"
                                    : std::string("the brain mask is empty"));
    if (uncovered) c.warn(o.func + ": " + toString(uncovered) + " mask voxels left the grid in some volume's motion; they are masked out");
}

// The inference's fixed parts: the design as the GLS fits it (all kept volumes, an indicator
// column per censored volume, which is GLS with those volumes left out), the degrees of
// freedom, and the bias correction of the residual autocorrelations: against that design in
// events mode, against the detrending (Legendre polynomial or none, plus the confounds) in
// design-free mode.
void prepareInference(PrepContext& c) {
    const PrepOptions& o = c.o;
    const size_t T = c.T;
    c.arOrder = o.arOrder >= 0 ? o.arOrder : (c.glm ? 1 : 2);
    if (c.glm) c.dof = static_cast<double>(c.uncensored) - static_cast<double>(c.design.X.size());
    std::vector<std::vector<double>> detrending;  // design-free: what the pass removes
    if (c.glm && (c.arOrder > 0 || o.clusterP > 0)) {
        c.fitX = c.design.X;
        for (size_t t = 0; t < T; ++t)
            if (c.censored[t]) {
                std::vector<double> e(T, 0.0);
                e[t] = 1.0;
                c.fitX.push_back(std::move(e));
            }
    } else if (!c.glm && c.arOrder > 0) {
        const int order = o.highpass > 0 ? 0 : c.polort;
        for (int k = 0; k <= order; ++k) {
            std::vector<double> col(T);
            for (size_t t = 0; t < T; ++t) col[t] = std::pow(T > 1 ? 2.0 * static_cast<double>(t) / static_cast<double>(T - 1) - 1.0 : 0.0, k);
            detrending.push_back(std::move(col));
        }
        for (const auto& x : c.confoundX) detrending.push_back(x);
    }
    if (c.arOrder == 0) return;
    const std::vector<std::vector<double>>& fitted = c.glm ? c.fitX : detrending;
    if (T <= fitted.size() + static_cast<size_t>(c.arOrder) + 2)
        throw FormatError("--ar-order", "", toString(c.arOrder), "the " + toString(T) + " kept volumes are too few to estimate it beside the " +
                                                                 toString(fitted.size()) + " regressors; use --ar-order 0");
    c.arFix = std::make_unique<ResidualAutocorrelation>(fitted, c.arOrder);
    c.arRho.assign(static_cast<size_t>(c.V) * static_cast<size_t>(c.arOrder), 0.0f);
}

// What both models need: the smoothing σ, the scratch store and maps for the
// results, the baseline, the detrender and (events mode) the fit. Both modes
// check the baseline, so a bad --baseline fails alike in either.
void prepareModel(PrepContext& c) {
    const PrepOptions& o = c.o;
    const size_t T = c.T;
    c.sigma = o.fwhm > 0 ? fwhmToSigmaVoxels(o.fwhm, voxelSizes(c.fgrid)) : std::array<double, 3>{0, 0, 0};
    const std::string scratchDir = fs::path(o.output).has_parent_path() ? fs::path(o.output).parent_path().string() : ".";
    c.scratch = std::make_unique<ScratchVolumes>(c.V, T, scratchDir, 512ull << 20);
    c.noiseUnits.assign(c.V, 0.0f);
    c.tmap.assign(c.glm ? c.V : 0, 0.0f);
    c.powerMap.assign(c.glm ? 0 : c.V, 0.0f);
    c.baseline = parseBaseline(o.baseline);
    if (c.baseline.kind == Baseline::First && c.baseline.first > T)
        throw FormatError("--baseline", "N", toString(c.baseline.first), "more than the " + toString(T) + " kept volumes");
    c.restVolume.assign(T, true);
    if (!o.events.empty())
        for (size_t t = 0; t < T; ++t) c.restVolume[t] = !c.design.inTask[t];
    if (c.baseline.kind == Baseline::Rest && std::none_of(c.restVolume.begin(), c.restVolume.end(), [](bool b) { return b; }))
        throw FormatError(o.events, "", "", "--baseline rest: every volume lies inside a task block");
    if (c.censoring()) {
        const std::string counts = "leaves " + toString(c.uncensored) + " of the " + toString(T) + " kept volumes uncensored";
        const size_t need = c.glm ? c.design.X.size() + 2 : 2;
        if (c.uncensored < need)
            throw FormatError("--fd-censor", "", toString(o.fdCensor),
                              counts + "; the " + (c.glm ? "events model needs at least its " + toString(c.design.X.size()) + " columns + 2"
                                                         : std::string("design-free model needs at least 2")));
        for (size_t t = 0; t < T; ++t)
            if (c.censored[t]) c.restVolume[t] = false;
        if (c.baseline.kind == Baseline::Rest && std::none_of(c.restVolume.begin(), c.restVolume.end(), [](bool b) { return b; }))
            throw FormatError("--fd-censor", "", toString(o.fdCensor), counts + ", none of them at rest (--baseline rest)");
        if (c.baseline.kind == Baseline::First &&
            std::all_of(c.censored.begin(), c.censored.begin() + static_cast<std::ptrdiff_t>(c.baseline.first), [](bool b) { return b; }))
            throw FormatError("--fd-censor", "", toString(o.fdCensor), "censors all of the first " + toString(c.baseline.first) + " volumes (--baseline " + o.baseline + ")");
    }
    c.detrender = std::make_unique<PolynomialDetrender>(T, o.highpass > 0 ? 0 : c.polort);
    const std::vector<float> tkernel = gaussianKernel(o.tsigma);
    c.kernelNorm = 0.0;
    for (float k : tkernel) c.kernelNorm += static_cast<double>(k) * k;
    c.kernelNorm = std::sqrt(c.kernelNorm);
    if (c.glm && !c.confoundX.empty()) {
        // A confound that repeats the drift or another confound is named here; OlsFit would name it by position only.
        NuisanceRegressor(T, o.highpass > 0 ? 0 : c.polort, c.confoundX, c.confoundNames, c.censored, o.confounds);
    }
    if (c.glm && c.censoring()) {
        // The fit sees the uncensored volumes only: the design's rows there.
        Design kept = c.design;
        kept.timepoints = c.uncensored;
        for (auto& col : kept.X) {
            std::vector<double> rows;
            for (size_t t = 0; t < T; ++t)
                if (!c.censored[t]) rows.push_back(col[t]);
            col = std::move(rows);
        }
        c.ols = std::make_unique<OlsFit>(kept);
    } else if (c.glm) {
        c.ols = std::make_unique<OlsFit>(c.design);
    }
    if (!c.glm && !c.confoundX.empty())
        c.nuisance = std::make_unique<NuisanceRegressor>(T, o.highpass > 0 ? 0 : c.polort, c.confoundX, c.confoundNames, c.censored, o.confounds);
    prepareInference(c);
}

// Slices a slab of the per-voxel passes holds: its float series kept around 256 MB.
int64_t slabHeight(const PrepContext& c) {
    const uint64_t slice = static_cast<uint64_t>(c.fd[0] * c.fd[1]);
    return std::clamp<int64_t>(static_cast<int64_t>((256ull << 20) / (sizeof(float) * slice * c.T)), 1, c.fd[2]);
}

// Runs `perVoxel(x, voxel, work)` on the series x[0..T) of every in-mask voxel
// (`voxel` its index in the functional grid, `work` per-thread scratch of 2T+16
// floats) after spatial smoothing, slab of slices by slab, in parallel, and
// stores the series it leaves in the scratch store. Out-of-mask series are 0.
template <class PerVoxel>
void modelSlabs(PrepContext& c, const PerVoxel& perVoxel) {
    const PrepOptions& o = c.o;
    const size_t T = c.T, K = c.K;
    const uint64_t V = c.V;
    const std::array<int64_t, 3>& fd = c.fd;
    // The slab is read with a margin of 3σ slices, so its own slices smooth as in the whole volume.
    const int64_t margin = static_cast<int64_t>(std::ceil(3.0 * c.sigma[2]));
    const int64_t slice = fd[0] * fd[1];
    const int64_t slabSlices = slabHeight(c);
    c.progress.total(static_cast<uint64_t>((fd[2] + slabSlices - 1) / slabSlices));
    for (int64_t z0 = 0; z0 < fd[2]; z0 += slabSlices) {
        const int64_t z1 = std::min(fd[2], z0 + slabSlices);
        const int64_t zm0 = std::max<int64_t>(0, z0 - margin), zm1 = std::min(fd[2], z1 + margin);
        const std::array<int64_t, 3> subDims = {fd[0], fd[1], zm1 - zm0};
        const uint64_t subVox = static_cast<uint64_t>(slice * (zm1 - zm0));
        const uint64_t keepVox = static_cast<uint64_t>(slice * (z1 - z0));
        const uint64_t keepFrom = static_cast<uint64_t>(slice * (z0 - zm0));
        FloatBuffer series;  // voxel-major: series[v * T + t], every element written below
        resizeLarge(series, static_cast<size_t>(keepVox * T));
        const uint8_t* subMask = c.mask.data() + slice * zm0;
        // smooth: each volume of the slab, inside the mask.
        tbb::enumerable_thread_specific<std::vector<float>> subBuf;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, T, 1), [&](const tbb::blocked_range<size_t>& r) {
            std::vector<float>& sub = subBuf.local();
            sub.resize(subVox);
            for (size_t t = r.begin(); t < r.end(); ++t) {
                c.func.valuesToFloat(sub.data(), (t + K) * V + static_cast<uint64_t>(slice * zm0), subVox);
                for (uint64_t i = 0; i < subVox; ++i)
                    if (!subMask[i] || !std::isfinite(sub[i])) sub[i] = 0.0f;
                if (o.fwhm > 0) smoothGaussian3D(sub.data(), subDims, c.sigma, subMask);
                for (uint64_t v = 0; v < keepVox; ++v) series[v * T + t] = sub[keepFrom + v];
            }
        });
        tbb::enumerable_thread_specific<std::vector<float>> work;
        const uint64_t base = static_cast<uint64_t>(slice * z0);
        tbb::parallel_for(tbb::blocked_range<uint64_t>(0, keepVox, 256), [&](const tbb::blocked_range<uint64_t>& r) {
            std::vector<float>& w = work.local();
            w.resize(2 * T + 16);
            for (uint64_t v = r.begin(); v < r.end(); ++v) {
                float* x = series.data() + v * T;
                const uint64_t gv = base + v;
                if (!c.mask[gv]) {
                    std::fill(x, x + T, 0.0f);
                    continue;
                }
                perVoxel(x, gv, w);
            }
        });
        std::vector<float> column(keepVox);
        for (size_t t = 0; t < T; ++t) {
            for (uint64_t v = 0; v < keepVox; ++v) column[v] = series[v * T + t];
            c.scratch->write(t, base, column.data(), keepVox);
        }
        c.progress.update(static_cast<uint64_t>(z1 / slabSlices));
    }
}

double seriesMean(const float* x, size_t T) {
    double mean = 0.0;
    for (size_t t = 0; t < T; ++t) mean += x[t];
    return mean / static_cast<double>(T);
}

// The factor from signal to the output units: per noise σ (z), per cent of the mean (psc), or none (diff).
double unitScale(const std::string& units, double noise, double mean) {
    return units == "z" ? (noise > 0 ? 1.0 / noise : 0.0) : units == "psc" ? (mean > 0 ? 100.0 / mean : 0.0) : 1.0;
}

// detrend: FSL's high-pass (which restores the mean, removed here) or the Legendre polynomial.
void detrend(const PrepContext& c, float* x, double mean, std::vector<float>& w) {
    if (c.o.highpass > 0) {
        highpassFsl(x, c.T, c.o.highpass, c.tr, w);
        for (size_t t = 0; t < c.T; ++t) x[t] = static_cast<float>(x[t] - mean);
    } else {
        c.detrender->detrend(x);
    }
}

// noise: the robust σ of the detrended series, as it will be after temporal smoothing.
double noiseSigma(const PrepContext& c, const float* x, std::vector<float>& w) {
    return robustNoiseSigma(x, c.T, w) * (c.o.tsigma > 0 ? c.kernelNorm : 1.0);
}

// baseline: the level activity is measured from.
double baselineOf(const PrepContext& c, const float* x, std::vector<float>& w) {
    const size_t T = c.T;
    switch (c.baseline.kind) {
        case Baseline::Median: return median(x, T, w);
        case Baseline::Mean: return seriesMean(x, T);
        case Baseline::First: return seriesMean(x, c.baseline.first);
        case Baseline::Rest: {
            double s = 0.0;
            size_t n = 0;
            for (size_t t = 0; t < T; ++t)
                if (c.restVolume[t]) {
                    s += x[t];
                    ++n;
                }
            return s / static_cast<double>(n);
        }
    }
    return 0.0;
}

// The uncensored samples of x in order, in `kept` (x itself when nothing is censored); their count in n.
const float* uncensoredOf(const PrepContext& c, const float* x, std::vector<float>& kept, size_t& n) {
    n = c.uncensored;
    if (!c.censoring()) return x;
    kept.clear();
    for (size_t t = 0; t < c.T; ++t)
        if (!c.censored[t]) kept.push_back(x[t]);
    return kept.data();
}

// The brain's median of each autocorrelation lag (the mask's voxels with a noise estimate).
std::vector<double> brainMedianRho(const PrepContext& c) {
    const int p = c.arOrder;
    std::vector<double> out(static_cast<size_t>(p), 0.0);
    for (int l = 0; l < p; ++l) {
        std::vector<float> v;
        for (uint64_t i = 0; i < c.V; ++i)
            if (c.mask[i] && c.noiseUnits[i] > 0) v.push_back(c.arRho[i * p + l]);
        out[l] = percentile(v, 50.0);
    }
    return out;
}

// Design-free, --ar-order p > 0: the detrended series' autocorrelation (bias corrected against
// the detrending), for the brain's noise model.
void recordAutocorrelation(PrepContext& c, const float* x, uint64_t gv) {
    const int p = c.arOrder;
    if (p == 0) return;
    double a[16], rho[16];
    lagSums(x, c.T, p, a);
    c.arFix->correct(a, rho);
    for (int l = 0; l < p; ++l) c.arRho[gv * p + l] = static_cast<float>(rho[l]);
}

// Design-free: the linear part of a voxel's pass (what acts on the noise before its squares are
// summed), step for step as stageTemporalModel and temporalModelWithConfounds take them:
// detrending (or censored-volume interpolation, high-pass and the confound regression), then
// temporal smoothing. The baseline, a median, is left out: it is near 0 after detrending.
void linearPipeline(const PrepContext& c, float* x, std::vector<float>& w) {
    const size_t T = c.T;
    if (c.nuisance) {
        if (c.censoring()) interpolateCensored(x, c.censored);
        if (c.o.highpass > 0) highpassFsl(x, T, c.o.highpass, c.tr, w);
        c.nuisance->regress(x);
        if (c.censoring()) interpolateCensored(x, c.censored);
    } else {
        detrend(c, x, seriesMean(x, T), w);
    }
    if (c.o.tsigma > 0) smoothGaussian1D(x, T, c.o.tsigma, w);
}

// Design-free: the power test's null distribution and the noise model behind it.
//
// With --ar-order p > 0, one AR(p) model of the brain's noise, from the median of the voxels'
// autocorrelations (activity is in the series: no model separates it, and a voxel's own estimate
// would take a block's slow rise for noise; the median over the brain is the noise's). It
// corrects the single pass's white-noise assumptions with factors the same for every voxel: the
// robust σ from first differences measures σ·sqrt(1 - ρ_1), and temporal smoothing by kernel k
// scales the noise by sqrt(Σ_ij k_i k_j ρ_|i-j|), not sqrt(Σ k²).
//
// The power is the mean over the n counted volumes of z_t², z = L e / σ_s: L the pass's linear
// part, e the noise (covariance σ² V, V the model's correlations; white with --ar-order 0), σ_s
// its smoothed σ. Its null law is then a weighted sum of χ²₁ with weights the eigenvalues of
// A = L V Lᵀ / (n σ_s²/σ²), which Satterthwaite's scaled χ² matches in mean and variance:
// power ~ g·χ²(ν) with ν = tr(A)²/tr(A²) (the effective number of independent samples) and
// g = tr(A²)/tr(A). The detrending's and the confounds' lost degrees of freedom are in it, and
// so are the smoothing's and the noise's correlations.
void designFreeNoiseModel(PrepContext& c) {
    const PrepOptions& o = c.o;
    const size_t T = c.T;
    const std::vector<float> kernel = o.tsigma > 0 ? gaussianKernel(o.tsigma) : std::vector<float>{1.0f};
    const size_t K = kernel.size();
    std::vector<double> rho(T + K + 1, 0.0);
    rho[0] = 1.0;
    if (c.arOrder > 0) {
        c.arBrain = brainMedianRho(c);
        rho = arAutocorrelation(yuleWalker(c.arBrain), T + K + 1);
    }
    double var0 = 0.0;  // Σ_ij k_i k_j ρ_|i-j|: the smoothed noise's variance over the innovations'
    for (size_t i = 0; i < K; ++i)
        for (size_t j = 0; j < K; ++j) var0 += static_cast<double>(kernel[i]) * kernel[j] * rho[i > j ? i - j : j - i];
    if (c.arOrder > 0) {
        const double whiteSmoothing = o.tsigma > 0 ? c.kernelNorm : 1.0;
        c.noiseFactor = std::sqrt(var0) / whiteSmoothing / std::sqrt(std::max(1e-6, 1.0 - rho[1]));
        const double g = c.noiseFactor;
        // Activity in z units was divided by the white-noise σ; the power, a mean of its squares, too.
        if (o.units == "z") c.activityScale = 1.0 / g;
        for (uint64_t i = 0; i < c.V; ++i) {
            if (o.units != "z") c.noiseUnits[i] = static_cast<float>(c.noiseUnits[i] * g);
            c.powerMap[i] = static_cast<float>(c.powerMap[i] / (g * g));
        }
    }
    // L, column by column (the pass applied to unit impulses), its counted rows only.
    std::vector<size_t> rows;
    for (size_t t = 0; t < T; ++t)
        if (!c.nuisance || !c.censored[t]) rows.push_back(t);
    const size_t n = rows.size();
    std::vector<double> L(n * T);  // L[r·T + j]
    tbb::parallel_for(size_t(0), T, [&](size_t j) {
        std::vector<float> x(T, 0.0f), w(2 * T + 16);
        x[j] = 1.0f;
        linearPipeline(c, x.data(), w);
        for (size_t r = 0; r < n; ++r) L[r * T + j] = x[rows[r]];
    });
    // B = L V (V Toeplitz), then A = B Lᵀ, scaled.
    std::vector<double> B(n * T);
    tbb::parallel_for(size_t(0), n, [&](size_t r) {
        for (size_t j = 0; j < T; ++j) {
            double s = 0.0;
            for (size_t k = 0; k < T; ++k) s += L[r * T + k] * rho[k > j ? k - j : j - k];
            B[r * T + j] = s;
        }
    });
    std::vector<double> A(n * n);
    tbb::parallel_for(size_t(0), n, [&](size_t r) {
        for (size_t q = 0; q < n; ++q) {
            double s = 0.0;
            for (size_t k = 0; k < T; ++k) s += B[r * T + k] * L[q * T + k];
            A[r * n + q] = s / (static_cast<double>(n) * var0);
        }
    });
    double trA = 0.0, trA2 = 0.0;
    for (size_t r = 0; r < n; ++r) trA += A[r * n + r];
    for (double a : A) trA2 += a * a;
    c.effectiveSamples = trA * trA / trA2;
    c.powerScale = trA2 / trA;
}

// Design-free with confounds: as below, but the drift and the confounds are one least-squares
// fit over the uncensored volumes, and the noise, baseline and power see those volumes only.
// Censored samples are interpolated from their uncensored neighbours before the high-pass and
// again before temporal smoothing, so their spikes reach no other volume; their activity is 0.
void temporalModelWithConfounds(PrepContext& c, float* x, uint64_t gv, std::vector<float>& w, std::vector<float>& keptBuf,
                                std::vector<float>& noiseBuf) {
    const size_t T = c.T;
    size_t n = 0;
    const float* kept0 = uncensoredOf(c, x, keptBuf, n);  // sets n: a statement of its own (argument order is unspecified)
    const double mean = seriesMean(kept0, n);
    if (c.censoring()) interpolateCensored(x, c.censored);
    if (c.o.highpass > 0) highpassFsl(x, T, c.o.highpass, c.tr, w);  // the regression's constant removes the mean it restores
    c.nuisance->regress(x);
    if (c.censoring()) interpolateCensored(x, c.censored);
    recordAutocorrelation(c, x, gv);
    const float* kept = uncensoredOf(c, x, keptBuf, n);
    const double noise = robustNoiseSigma(kept, n, noiseBuf) * (c.o.tsigma > 0 ? c.kernelNorm : 1.0);
    if (c.o.tsigma > 0) smoothGaussian1D(x, T, c.o.tsigma, w);
    kept = uncensoredOf(c, x, keptBuf, n);
    double b = 0.0;
    switch (c.baseline.kind) {
        case Baseline::Median: b = median(kept, n, noiseBuf); break;
        case Baseline::Mean: b = seriesMean(kept, n); break;
        case Baseline::First:
        case Baseline::Rest: {
            size_t m = 0;
            for (size_t t = 0; t < T; ++t)
                if (!c.censored[t] && (c.baseline.kind == Baseline::Rest ? c.restVolume[t] : t < c.baseline.first)) {
                    b += x[t];
                    ++m;
                }
            b /= static_cast<double>(m);
            break;
        }
    }
    const double unit = unitScale(c.o.units, noise, mean);
    double power = 0.0;
    for (size_t t = 0; t < T; ++t) {
        if (c.censored[t]) {
            x[t] = 0.0f;  // the data here is not trusted
            continue;
        }
        x[t] = static_cast<float>((x[t] - b) * unit);
        const double zs = noise > 0 ? x[t] / (noise * unit) : 0.0;
        power += zs * zs;
    }
    c.noiseUnits[gv] = static_cast<float>(noise * unit);
    c.powerMap[gv] = static_cast<float>(power / static_cast<double>(n));
}

// Design-free: smooth, detrend, noise, temporal smoothing, baseline, units; and each voxel's power.
void stageTemporalModel(PrepContext& c) {
    prepareModel(c);
    const size_t T = c.T;
    if (c.nuisance) {
        tbb::enumerable_thread_specific<std::vector<float>> keptBufs, noiseBufs;
        modelSlabs(c, [&c, &keptBufs, &noiseBufs](float* x, uint64_t gv, std::vector<float>& w) {
            temporalModelWithConfounds(c, x, gv, w, keptBufs.local(), noiseBufs.local());
        });
        designFreeNoiseModel(c);
        return;
    }
    modelSlabs(c, [&c, T](float* x, uint64_t gv, std::vector<float>& w) {
        const double mean = seriesMean(x, T);
        detrend(c, x, mean, w);
        recordAutocorrelation(c, x, gv);
        const double noise = noiseSigma(c, x, w);
        if (c.o.tsigma > 0) smoothGaussian1D(x, T, c.o.tsigma, w);
        const double b = baselineOf(c, x, w);
        const double unit = unitScale(c.o.units, noise, mean);
        c.noiseUnits[gv] = static_cast<float>(noise * unit);
        double power = 0.0;  // mean squared activity in noise sigmas: ~1 for noise alone
        for (size_t t = 0; t < T; ++t) {
            const double y = (x[t] - b) * unit;
            x[t] = static_cast<float>(y);
            const double zs = noise > 0 ? x[t] / (noise * unit) : 0.0;
            power += zs * zs;
        }
        c.powerMap[gv] = static_cast<float>(power / static_cast<double>(T));
    });
    designFreeNoiseModel(c);
}

// Runs `perVoxel(x, voxel, work)` again on the series modelSlabs stored (slab by slab, in
// parallel) and stores what it leaves: a second pass over the model's own series.
template <class PerVoxel>
void refitSlabs(PrepContext& c, const PerVoxel& perVoxel) {
    const size_t T = c.T;
    const int64_t slice = c.fd[0] * c.fd[1];
    const int64_t slabSlices = slabHeight(c);
    for (int64_t z0 = 0; z0 < c.fd[2]; z0 += slabSlices) {
        const int64_t z1 = std::min(c.fd[2], z0 + slabSlices);
        const uint64_t keepVox = static_cast<uint64_t>(slice * (z1 - z0)), base = static_cast<uint64_t>(slice * z0);
        FloatBuffer series;
        resizeLarge(series, static_cast<size_t>(keepVox * T));
        std::vector<float> column(keepVox);
        for (size_t t = 0; t < T; ++t) {
            c.scratch->readRange(t, base, column.data(), keepVox);
            for (uint64_t v = 0; v < keepVox; ++v) series[v * T + t] = column[v];
        }
        tbb::enumerable_thread_specific<std::vector<float>> work;
        tbb::parallel_for(tbb::blocked_range<uint64_t>(0, keepVox, 256), [&](const tbb::blocked_range<uint64_t>& r) {
            std::vector<float>& w = work.local();
            w.resize(2 * T + 16);
            for (uint64_t v = r.begin(); v < r.end(); ++v)
                if (c.mask[base + v]) perVoxel(series.data() + v * T, base + v, w);
        });
        for (size_t t = 0; t < T; ++t) {
            for (uint64_t v = 0; v < keepVox; ++v) column[v] = series[v * T + t];
            c.scratch->write(t, base, column.data(), keepVox);
        }
    }
}

// FSL FILM's regularization of the autocorrelation estimates, "smoothed within tissue": each
// voxel's ρ_1..ρ_p become the mean of its neighbours' within the mask, weighted by a Gaussian of
// the distance (FWHM --ar-fwhm) and, as SUSAN does, by exp(-(ΔI/b)²) of the difference of the
// voxel's mean intensity over the uncensored volumes (b: 10 % of its 98th percentile in the mask), so grey matter, white
// matter and CSF, whose noise differs, do not mix. Deterministic: each voxel alone, in parallel.
void smoothWithinTissue(PrepContext& c) {
    const int p = c.arOrder;
    if (!(c.o.arFwhm > 0) || p == 0) return;
    const std::array<double, 3> sigma = fwhmToSigmaVoxels(c.o.arFwhm, voxelSizes(c.fgrid));
    const std::array<int64_t, 3>& d = c.fd;
    int64_t radius[3];
    std::vector<double> wAxis[3];
    for (int a = 0; a < 3; ++a) {
        radius[a] = std::min<int64_t>(static_cast<int64_t>(std::ceil(2.0 * sigma[a])), d[a] - 1);
        for (int64_t k = -radius[a]; k <= radius[a]; ++k)
            wAxis[a].push_back(sigma[a] > 0 ? std::exp(-0.5 * static_cast<double>(k * k) / (sigma[a] * sigma[a])) : (k == 0 ? 1.0 : 0.0));
    }
    std::vector<float> inMask;
    for (uint64_t i = 0; i < c.V; ++i)
        if (c.mask[i]) inMask.push_back(c.voxelMean[i]);
    const double b = std::max(1e-12, 0.1 * percentile(inMask, 98.0));
    const std::vector<float> in = c.arRho;
    const float* mean = c.voxelMean.data();
    tbb::parallel_for(int64_t(0), d[2], [&](int64_t z) {
        std::vector<double> acc(static_cast<size_t>(p));
        for (int64_t y = 0; y < d[1]; ++y)
            for (int64_t x = 0; x < d[0]; ++x) {
                const uint64_t v = static_cast<uint64_t>(x + d[0] * (y + d[1] * z));
                if (!c.mask[v]) continue;
                std::fill(acc.begin(), acc.end(), 0.0);
                double wsum = 0.0;
                for (int64_t k = std::max<int64_t>(0, z - radius[2]); k <= std::min(d[2] - 1, z + radius[2]); ++k)
                    for (int64_t j = std::max<int64_t>(0, y - radius[1]); j <= std::min(d[1] - 1, y + radius[1]); ++j)
                        for (int64_t i = std::max<int64_t>(0, x - radius[0]); i <= std::min(d[0] - 1, x + radius[0]); ++i) {
                            const uint64_t u = static_cast<uint64_t>(i + d[0] * (j + d[1] * k));
                            if (!c.mask[u]) continue;
                            const double di = (mean[u] - mean[v]) / b;
                            const double w = wAxis[0][i - x + radius[0]] * wAxis[1][j - y + radius[1]] * wAxis[2][k - z + radius[2]] * std::exp(-di * di);
                            wsum += w;
                            for (int l = 0; l < p; ++l) acc[l] += w * in[u * p + l];
                        }
                for (int l = 0; l < p; ++l) c.arRho[v * p + l] = static_cast<float>(acc[l] / wsum);
            }
    });
}

// An AR(1) coefficient's bin: 0.01 wide, within ±0.98 (nipy bins the same way; at 0.01 the
// t values differ from an exact fit's by far less than their sampling error).
int arBin(float rho) { return static_cast<int>(std::lround(std::clamp(static_cast<double>(rho), -0.98, 0.98) * 100.0)); }

// Sign flips for the permutation test: row j, n signs ±1 (row 0 all +1: the data as they are),
// each the top bit of counterHash(seed, the sign-flip stream, j, t), so any thread count draws the same.
std::vector<int8_t> signFlips(uint64_t seed, int permutations, size_t n) {
    constexpr uint64_t kStreamSignFlips = 0x5349474eull;  // "SIGN"
    std::vector<int8_t> s(static_cast<size_t>(permutations) * n, 1);
    for (size_t j = 1; j < static_cast<size_t>(permutations); ++j)
        for (size_t t = 0; t < n; ++t) s[j * n + t] = (counterHash(seed, kStreamSignFlips, j, t) >> 63) ? int8_t{-1} : int8_t{1};
    return s;
}

// The sizes of the 26-connected clusters of same-sign voxels among `hits` (v + 1 positive,
// -(v + 1) negative); `label` is a V-sized scratch of zeros, left zero.
std::vector<int64_t> clusterSizes(const std::vector<int64_t>& hits, const std::array<int64_t, 3>& d, std::vector<int8_t>& label) {
    for (int64_t h : hits) label[static_cast<size_t>(std::llabs(h) - 1)] = h > 0 ? 1 : -1;
    std::vector<int64_t> sizes, stack;
    for (int64_t h : hits) {
        const int64_t v0 = std::llabs(h) - 1;
        const int8_t sign = h > 0 ? 1 : -1;
        if (label[static_cast<size_t>(v0)] != sign) continue;  // already counted (marked 2·sign)
        label[static_cast<size_t>(v0)] = static_cast<int8_t>(2 * sign);
        stack.assign(1, v0);
        int64_t size = 0;
        while (!stack.empty()) {
            const int64_t v = stack.back();
            stack.pop_back();
            ++size;
            const int64_t x = v % d[0], y = (v / d[0]) % d[1], z = v / (d[0] * d[1]);
            for (int64_t dz = -1; dz <= 1; ++dz)
                for (int64_t dy = -1; dy <= 1; ++dy)
                    for (int64_t dx = -1; dx <= 1; ++dx) {
                        const int64_t i = x + dx, j = y + dy, k = z + dz;
                        if (i < 0 || j < 0 || k < 0 || i >= d[0] || j >= d[1] || k >= d[2]) continue;
                        const int64_t u = i + d[0] * (j + d[1] * k);
                        if (label[static_cast<size_t>(u)] != sign) continue;
                        label[static_cast<size_t>(u)] = static_cast<int8_t>(2 * sign);
                        stack.push_back(u);
                    }
        }
        sizes.push_back(size);
    }
    for (int64_t h : hits) label[static_cast<size_t>(std::llabs(h) - 1)] = 0;
    return sizes;
}

// The largest |t| among the task regressors, signed.
double largestT(const std::vector<double>& t) {
    double best = 0.0;
    for (double tv : t)
        if (std::fabs(tv) > std::fabs(best)) best = tv;
    return best;
}

// The voxelwise |t| cut of --t-threshold or --p-threshold (two-sided, at the fit's dof).
double voxelwiseTCut(const PrepContext& c) {
    return c.o.pThreshold > 0 ? studentTwoSidedCut(c.o.pThreshold, c.dof) : c.o.tThreshold;
}

// Events mode: smooth, high-pass (the polynomial drift is in the design), the fit; the series
// becomes the fitted task signal in the units, and the largest |t| goes to the t map.
// --ar-order 0 without --cluster-p: OLS in one pass (white noise). Otherwise two passes: OLS,
// whose residuals give each voxel's autocorrelation (bias corrected, then smoothed within
// tissue), and GLS through that AR model's whitening, sharing one fit per AR(1) bin.
void stageGlm(PrepContext& c) {
    prepareModel(c);
    const PrepOptions& o = c.o;
    const size_t T = c.T;
    tbb::enumerable_thread_specific<OlsFit::Result> fits;
    tbb::enumerable_thread_specific<std::vector<float>> keptBufs;
    const auto prepared = [&c, T, &keptBufs](float* x, std::vector<float>& w, double& mean) {
        std::vector<float>& keptBuf = keptBufs.local();
        size_t n = 0;
        const float* kept = uncensoredOf(c, x, keptBuf, n);  // sets n: a statement of its own (argument order is unspecified)
        mean = seriesMean(kept, n);
        // A censored spike would leak into its neighbours through the high-pass filter's running
        // line, and into the whitened fit's rounding (its indicator column fits any value exactly).
        if (c.censoring()) interpolateCensored(x, c.censored);
        if (c.o.highpass > 0) highpassFsl(x, T, c.o.highpass, c.tr, w);
    };
    const auto display = [&c, T](float* x, uint64_t gv, const std::vector<double>& beta, double sigma2, const std::vector<double>& t, double mean) {
        c.tmap[gv] = static_cast<float>(largestT(t));
        const double sd = std::sqrt(std::max(sigma2, 0.0));
        const double unit = unitScale(c.o.units, sd, mean);
        c.noiseUnits[gv] = static_cast<float>(sd * unit);
        for (size_t s = 0; s < T; ++s) {
            double fitted = 0.0;
            for (size_t k = 0; k < c.design.taskCount; ++k) fitted += beta[k] * c.design.X[k][s];
            x[s] = static_cast<float>(fitted * unit);
        }
    };
    if (c.arOrder == 0 && !(o.clusterP > 0)) {
        modelSlabs(c, [&](float* x, uint64_t gv, std::vector<float>& w) {
            double mean = 0.0;
            prepared(x, w, mean);
            OlsFit::Result& fit = fits.local();
            size_t n = 0;
            c.ols->fit(uncensoredOf(c, x, keptBufs.local(), n), fit);
            display(x, gv, fit.beta, fit.sigma2, fit.t, mean);
        });
        return;
    }
    // Pass 1: the series as the fit sees them (stored), their means, and the residuals' autocorrelation.
    const int p = c.arOrder;
    c.voxelMean.assign(c.V, 0.0f);
    tbb::enumerable_thread_specific<std::vector<float>> residuals;
    modelSlabs(c, [&](float* x, uint64_t gv, std::vector<float>& w) {
        double mean = 0.0;
        prepared(x, w, mean);
        c.voxelMean[gv] = static_cast<float>(mean);
        if (p == 0) return;
        OlsFit::Result& fit = fits.local();
        size_t n = 0;
        c.ols->fit(uncensoredOf(c, x, keptBufs.local(), n), fit);
        c.noiseUnits[gv] = static_cast<float>(fit.sigma2 > 0 ? 1.0 : 0.0);  // marks voxels with noise, for the brain's median
        std::vector<float>& r = residuals.local();
        r.assign(T, 0.0f);
        for (size_t s = 0; s < T; ++s) {
            if (c.censored[s]) continue;  // an indicator column fits it exactly
            double v = x[s];
            for (size_t k = 0; k < c.design.X.size(); ++k) v -= fit.beta[k] * c.design.X[k][s];
            r[s] = static_cast<float>(v);
        }
        double a[16], rho[16];
        lagSums(r.data(), T, p, a);
        c.arFix->correct(a, rho);
        for (int l = 0; l < p; ++l) c.arRho[gv * p + l] = static_cast<float>(rho[l]);
    });
    if (p > 0) {
        c.arBrain = brainMedianRho(c);
        smoothWithinTissue(c);
    }
    // The shared GLS fits: one per AR(1) bin in use (AR(0): one, the identity).
    std::vector<std::unique_ptr<GlsFit>> bins(p <= 1 ? 197 : 0);
    if (p <= 1) {
        std::vector<int> used;
        std::vector<uint8_t> seen(197, 0);
        for (uint64_t i = 0; i < c.V; ++i)
            if (c.mask[i]) {
                const int b = p == 0 ? 0 : arBin(c.arRho[i]);
                if (!seen[b + 98]) used.push_back(b);
                seen[b + 98] = 1;
            }
        tbb::parallel_for(size_t(0), used.size(), [&](size_t k) {
            const int b = used[k];
            bins[b + 98] = std::make_unique<GlsFit>(c.fitX, c.design.taskCount, yuleWalker(p == 0 ? std::vector<double>{} : std::vector<double>{b / 100.0}));
        });
        c.glsModels = used.size();
    }
    // --cluster-p: the sign flips and the cluster-forming threshold.
    const bool permuting = o.clusterP > 0;
    const std::vector<int8_t> flips = permuting ? signFlips(o.seed, o.permutations, T) : std::vector<int8_t>{};
    const double clusterCut = permuting ? voxelwiseTCut(c) : 0.0;
    tbb::enumerable_thread_specific<std::vector<std::pair<int, int64_t>>> hits;
    tbb::enumerable_thread_specific<GlsFit::Result> glsFits, permFits;
    tbb::enumerable_thread_specific<std::vector<double>> whitenedBufs, nullBufs, flippedBufs;
    std::atomic<uint64_t> ownModels{0};
    // Pass 2: GLS, the display, and each permutation's t beyond the cluster-forming cut.
    refitSlabs(c, [&](float* x, uint64_t gv, std::vector<float>&) {
        std::unique_ptr<GlsFit> own;
        const GlsFit* g = nullptr;
        if (p <= 1) {
            g = bins[(p == 0 ? 0 : arBin(c.arRho[gv])) + 98].get();
        } else {
            std::vector<double> rho(c.arRho.begin() + static_cast<std::ptrdiff_t>(gv * p), c.arRho.begin() + static_cast<std::ptrdiff_t>((gv + 1) * p));
            own = std::make_unique<GlsFit>(c.fitX, c.design.taskCount, yuleWalker(rho));
            g = own.get();
            ownModels.fetch_add(1, std::memory_order_relaxed);
        }
        GlsFit::Result& fit = glsFits.local();
        std::vector<double>& wy = whitenedBufs.local();
        g->fit(x, fit, wy);
        if (permuting) {
            std::vector<double>& e = nullBufs.local();
            std::vector<double>& f = flippedBufs.local();
            e.resize(T);
            f.resize(T);
            g->nullResidual(wy.data(), e.data());
            double ee = 0.0;
            for (size_t s = 0; s < T; ++s) ee += e[s] * e[s];
            GlsFit::Result& pf = permFits.local();
            auto& mine = hits.local();
            for (int j = 0; j < o.permutations; ++j) {
                const int8_t* sg = &flips[static_cast<size_t>(j) * T];
                for (size_t s = 0; s < T; ++s) f[s] = sg[s] * e[s];
                g->fitWhitened(f.data(), ee, pf);
                const double tv = largestT(pf.t);
                if (std::fabs(tv) > clusterCut) mine.emplace_back(j, tv > 0 ? static_cast<int64_t>(gv) + 1 : -static_cast<int64_t>(gv) - 1);
            }
        }
        display(x, gv, fit.beta, fit.sigma2, fit.t, c.voxelMean[gv]);
    });
    if (p > 1) c.glsModels = ownModels.load();
    if (permuting) {
        // Per permutation: v + 1 (t > cut) or -(v + 1) (t < -cut).
        std::vector<std::vector<int64_t>> byPermutation(static_cast<size_t>(o.permutations));
        for (const auto& mine : hits)
            for (const auto& [j, h] : mine) byPermutation[static_cast<size_t>(j)].push_back(h);
        c.permutationMax.assign(static_cast<size_t>(o.permutations), 0);
        std::vector<int8_t> label(c.V, 0);
        for (size_t j = 0; j < byPermutation.size(); ++j) {
            std::vector<int64_t>& h = byPermutation[j];
            std::sort(h.begin(), h.end(), [](int64_t a, int64_t b) { return std::llabs(a) < std::llabs(b); });  // thread order out
            for (int64_t sz : clusterSizes(h, c.fd, label)) c.permutationMax[j] = std::max(c.permutationMax[j], sz);
            h.clear();
            h.shrink_to_fit();
        }
    }
}

// Keeps the voxels of `map` above `cut` (in |value| for the t map) inside the mask, in clusters of
// at least `minVoxels` voxels (same sign), as the significant set.
void keepSignificant(PrepContext& c, const std::vector<float>& map, double cut, bool absolute, int64_t minVoxels) {
    if (!std::isfinite(cut)) {  // no voxel can pass (--fdr without a discovery)
        c.significant.assign(c.V, 0);
        c.significantCount = 0;
        return;
    }
    FloatVolume sig(c.fgrid);
    for (uint64_t i = 0; i < c.V; ++i)
        sig.voxels[i] = c.mask[i] && (absolute ? std::fabs(map[i]) : map[i]) > cut ? map[i] : 0.0f;
    c.significantCount = clusterCleanup(sig.voxels.data(), c.fd, static_cast<float>(cut), std::max<int64_t>(minVoxels, 1));
    c.significant.resize(c.V);
    for (uint64_t i = 0; i < c.V; ++i) c.significant[i] = sig.voxels[i] != 0.0f;
}

// Benjamini–Hochberg over the mask's voxels with a noise estimate; the p cut, or -1 when none passes.
template <class PValue>
double fdrCut(const PrepContext& c, const PValue& pOf) {
    std::vector<double> p;
    for (uint64_t i = 0; i < c.V; ++i)
        if (c.mask[i] && c.noiseUnits[i] > 0) p.push_back(pOf(i));
    return benjaminiHochbergCut(std::move(p), c.o.fdr);
}

std::string fixed(double v, int decimals) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    return buf;
}

std::string pText(double p) {
    char buf[64];
    std::snprintf(buf, sizeof buf, p >= 0.001 ? "%.3g" : "%.2g", p);
    return buf;
}

// Events mode: the voxelwise cut (--t-threshold, --p-threshold or --fdr), then with --cluster-p the
// critical extent from the permutations' largest clusters.
void eventsSignificance(PrepContext& c, Json& inf) {
    const PrepOptions& o = c.o;
    std::string method = "t", legend;
    double cut = o.tThreshold, pCut = studentTwoSided(o.tThreshold, c.dof);
    int64_t minVoxels = o.minCluster;
    if (o.fdr > 0) {
        method = "fdr";
        const double pc = fdrCut(c, [&c](uint64_t i) { return studentTwoSided(c.tmap[i], c.dof); });
        // No discovery: a cut above every |t|.
        cut = pc > 0 ? studentTwoSidedCut(pc, c.dof) * (1.0 - 1e-12) : std::numeric_limits<double>::infinity();
        pCut = pc > 0 ? pc : 0.0;
        legend = "FDR q<" + pText(o.fdr) + (pc > 0 ? " (|t|>" + fixed(cut, 2) + ")" : " (none)");
    } else if (o.pThreshold > 0) {
        method = "p";
        cut = voxelwiseTCut(c);
        pCut = o.pThreshold;
        legend = "p<" + pText(o.pThreshold) + " (|t|>" + fixed(cut, 2) + ")";
    } else {
        legend = "|t|>" + fixed(cut, 2) + " (p<" + pText(pCut) + ")";
    }
    legend += " df" + fixed(c.dof, 0);
    if (o.clusterP > 0) {
        method = "cluster";
        // The critical extent: the smallest k with (1 + #{null permutations whose largest cluster >= k}) / N <= α.
        std::vector<int64_t> nullMax(c.permutationMax.begin() + 1, c.permutationMax.end());
        std::sort(nullMax.begin(), nullMax.end());
        const double N = static_cast<double>(o.permutations);
        int64_t k = 1;
        for (;; ++k) {
            const auto atLeast = static_cast<double>(nullMax.end() - std::lower_bound(nullMax.begin(), nullMax.end(), k));
            if ((1.0 + atLeast) / N <= o.clusterP) break;
        }
        minVoxels = k;
        inf.set("permutations", o.permutations);
        inf.set("seed", static_cast<unsigned long long>(o.seed));
        Json maxima = Json::array();
        for (int64_t m : c.permutationMax) maxima.push(static_cast<long long>(m));
        inf.set("permutation_maxima", maxima);
        legend += ", cluster p<" + pText(o.clusterP) + " (>=" + toString(k) + " vox, " + toString(o.permutations) + " perm)";
    } else if (o.minCluster > 1) {
        legend += ", >=" + toString(o.minCluster) + " vox";
    }
    if (c.arOrder > 0) legend += ", AR(" + toString(c.arOrder) + ")";
    keepSignificant(c, c.tmap, cut, true, minVoxels);
    inf.set("method", method);
    inf.set("statistic", "t");
    inf.set("df", c.dof);
    inf.set("effective_samples", Json());
    inf.set("cut", std::isfinite(cut) ? Json(cut) : Json());
    inf.set("p", pCut > 0 ? Json(pCut) : Json());
    inf.set("q", o.fdr > 0 ? Json(o.fdr) : Json());
    inf.set("cluster_p", o.clusterP > 0 ? Json(o.clusterP) : Json());
    inf.set("cluster_min_voxels", static_cast<long long>(std::max<int64_t>(minVoxels, 1)));
    if (!inf.find("permutations")) inf.set("permutations", Json());
    c.inference = inf;
    c.inference.set("legend", legend);
}

// Design-free: a voxel's power (mean squared activity in noise σ) against χ²(n_eff)/n_eff, the
// cut from --power-z (as a one-sided z), --p-threshold or --fdr. --ar-order 0 with neither of the
// last two keeps the white-noise rule: robust z over the brain's voxels (median + z·MAD).
void designFreeSignificance(PrepContext& c, Json& inf) {
    const PrepOptions& o = c.o;
    const double ne = c.effectiveSamples, g = c.powerScale;
    const auto pOf = [&c, ne, g](uint64_t i) { return chiSquareUpperTail(c.powerMap[i] / g, ne); };
    std::string method = "power", legend;
    double pCut = 0.0;
    inf.set("statistic", "chi2");
    inf.set("df", Json());
    inf.set("effective_samples", ne);
    inf.set("power_null_mean", g * ne);  // the power's mean under the null: below 1 by the degrees of freedom the detrending took
    inf.set("q", o.fdr > 0 ? Json(o.fdr) : Json());
    inf.set("cluster_p", Json());
    inf.set("permutations", Json());
    inf.set("cluster_min_voxels", static_cast<long long>(std::max<int64_t>(o.minCluster, 1)));
    const std::string extent = o.minCluster > 1 ? ", >=" + toString(o.minCluster) + " vox" : "";
    if (c.arOrder == 0 && !(o.pThreshold > 0) && !(o.fdr > 0)) {
        if (o.powerZ > 0) {
            std::vector<float> p;
            for (uint64_t i = 0; i < c.V; ++i)
                if (c.mask[i] && c.noiseUnits[i] > 0) p.push_back(c.powerMap[i]);
            const double med = percentile(p, 50.0);
            for (float& v : p) v = static_cast<float>(std::fabs(v - med));
            const double mad = 1.4826 * percentile(p, 50.0);
            c.powerCut = med + o.powerZ * mad;
            keepSignificant(c, c.powerMap, c.powerCut, false, o.minCluster);
        }
        inf.set("method", o.powerZ > 0 ? "power-robust-z" : "none");
        inf.set("cut", o.powerZ > 0 ? Json(c.powerCut) : Json());
        inf.set("p", Json());
        legend = o.powerZ > 0 ? "power robust z>" + fixed(o.powerZ, 1) + " (white noise)" + extent : "no significance test";
    } else {
        if (o.fdr > 0) {
            method = "fdr";
            pCut = fdrCut(c, pOf);
            legend = "FDR q<" + pText(o.fdr) + (pCut > 0 ? "" : " (none)");
        } else if (o.pThreshold > 0) {
            method = "p";
            pCut = o.pThreshold;
            legend = "p<" + pText(pCut);
        } else if (o.powerZ > 0) {
            pCut = normalUpperTail(o.powerZ);
            legend = "power p<" + pText(pCut) + " (z>" + fixed(o.powerZ, 1) + ")";
        } else {
            method = "none";
            legend = "no significance test";
        }
        c.powerCut = pCut > 0 ? g * chiSquareUpperCut(pCut, ne) * (1.0 - 1e-12) : std::numeric_limits<double>::infinity();
        if (method != "none") keepSignificant(c, c.powerMap, c.powerCut, false, o.minCluster);
        inf.set("method", method);
        inf.set("cut", std::isfinite(c.powerCut) ? Json(c.powerCut) : Json());
        inf.set("p", pCut > 0 ? Json(pCut) : Json());
        legend += " n_eff " + fixed(ne, 1) + extent;
    }
    legend += c.arOrder > 0 ? ", AR(" + toString(c.arOrder) + ") noise" : "";
    c.inference = inf;
    c.inference.set("legend", legend);
    // The statistic map: the power test's p as a z (the mask's voxels with a noise estimate).
    c.powerZ.assign(c.V, 0.0f);
    for (uint64_t i = 0; i < c.V; ++i)
        if (c.mask[i] && c.noiseUnits[i] > 0) c.powerZ[i] = static_cast<float>(normalUpperCut(std::clamp(pOf(i), 1e-300, 1.0 - 1e-15)));
}

// The floor and display thresholds, and the voxels that pass the significance test.
void stageSignificance(PrepContext& c) {
    const PrepOptions& o = c.o;
    std::vector<float> maskedNoise;
    for (uint64_t i = 0; i < c.V; ++i)
        if (c.mask[i] && c.noiseUnits[i] > 0) maskedNoise.push_back(c.noiseUnits[i]);
    c.noiseMedian = o.units == "z" ? 1.0 : percentile(maskedNoise, 50.0);
    c.floorThr = o.floorThreshold >= 0 ? o.floorThreshold : (c.glm ? 0.0 : o.floorSigmas * c.noiseMedian);
    c.defaultThr = std::max(c.floorThr, o.displaySigmas * c.noiseMedian);
    Json inf = Json::object();
    Json pw = Json::object();
    pw.set("order", c.arOrder);
    pw.set("fwhm_mm", c.glm && c.arOrder > 0 ? Json(o.arFwhm) : Json());
    pw.set("brain_median_rho", c.arBrain.empty() ? Json() : Json::arrayOf(c.arBrain));
    pw.set("models", c.glm && c.arOrder > 0 ? Json(static_cast<unsigned long long>(c.glsModels)) : Json());
    pw.set("noise_factor", c.glm ? Json() : Json(c.noiseFactor));
    inf.set("noise_model", pw);
    inf.set("prewhitening", c.arOrder > 0 ? (c.glm ? "AR(" + toString(c.arOrder) + ")" : "none (brain AR(" + toString(c.arOrder) + ") noise model)") : "none");
    if (c.glm) eventsSignificance(c, inf);
    else designFreeSignificance(c, inf);
}

// The kept-step indices of the censored volumes.
Json censoredJson(const PrepContext& c) {
    Json a = Json::array();
    for (size_t t : c.censoredSteps) a.push(static_cast<unsigned long long>(t));
    return a;
}

Json provenanceOf(const PrepContext& c) {
    const PrepOptions& o = c.o;
    Json provenance = Json::object();
    provenance.set("tool", "boldcast prep");
    provenance.set("version", kVersion);
    Json inputs = Json::object();
    inputs.set("func", o.func);
    inputs.set("struct", o.structural.empty() ? Json() : Json(o.structural));
    inputs.set("events", o.events.empty() ? Json() : Json(o.events));
    inputs.set("mask", o.mask.empty() ? Json() : Json(o.mask));
    inputs.set("confounds", o.confounds.empty() ? Json() : Json(o.confounds));
    provenance.set("inputs", inputs);
    Json params = Json::object();
    params.set("skip_volumes", o.skipVolumes);
    params.set("tr_seconds", c.tr);
    params.set("tr_source", o.tr > 0 ? "--tr" : "header");
    params.set("detrend", o.highpass > 0 ? "highpass" : "polynomial");
    params.set("polort", o.highpass > 0 ? Json() : Json(c.polort));
    params.set("highpass_seconds", o.highpass > 0 ? Json(o.highpass) : Json());
    params.set("fwhm_mm", o.fwhm);
    params.set("sigma_voxels", Json::arrayOf(c.sigma));
    params.set("tsigma_volumes", o.tsigma);
    params.set("baseline", o.baseline);
    params.set("units", o.units);
    params.set("min_cluster", static_cast<long long>(o.minCluster));
    params.set("floor_threshold", c.floorThr);
    params.set("t_threshold", c.glm ? Json(o.tThreshold) : Json());
    params.set("power_z", c.glm ? Json() : Json(o.powerZ));
    params.set("power_cut", c.glm || o.powerZ == 0 ? Json() : Json(c.powerCut));
    params.set("default_threshold", c.defaultThr);
    params.set("ar_order", c.arOrder);
    params.set("ar_fwhm_mm", c.glm && c.arOrder > 0 ? Json(o.arFwhm) : Json());
    params.set("p_threshold", o.pThreshold > 0 ? Json(o.pThreshold) : Json());
    params.set("fdr_q", o.fdr > 0 ? Json(o.fdr) : Json());
    params.set("cluster_p", o.clusterP > 0 ? Json(o.clusterP) : Json());
    params.set("permutations", o.clusterP > 0 ? Json(o.permutations) : Json());
    params.set("permutation_seed", o.clusterP > 0 ? Json(static_cast<unsigned long long>(o.seed)) : Json());
    params.set("mask", c.maskSource);
    params.set("mask_voxels", static_cast<unsigned long long>(c.maskCount));
    params.set("brick_size", o.brickSize);
    params.set("codec", o.codec);
    params.set("confound_strategy", o.confoundStrategy.empty() ? Json() : Json(o.confoundStrategy));
    params.set("confound_columns", Json::arrayOf(c.confoundNames));
    params.set("fd_censor_mm", o.fdCensor > 0 ? Json(o.fdCensor) : Json());
    params.set("censored_volumes", censoredJson(c));
    if (!o.confounds.empty() || o.realign) params.set("framewise_displacement", c.fdKept.empty() ? Json() : Json::arrayOf(c.fdKept));
    params.set("realign", o.realign ? c.realignRecord : Json());
    params.set("motion_regressors", o.motionRegressors.empty() ? Json() : Json(o.motionRegressors));
    params.set("coregister", c.coregisterRecord.isNull() ? Json() : c.coregisterRecord);
    provenance.set("parameters", params);
    if (!o.commandLine.empty()) provenance.set("command_line", Json::arrayOf(o.commandLine));
    return provenance;
}

// The six series as the motion record has them (annotation.h's FileMotion): mm and radians.
Json motionParametersJson(const std::vector<MotionParameters>& motion) {
    std::vector<double> p[6];
    for (const MotionParameters& m : motion) {
        const std::array<double, 6> v = motionValues(m);
        for (size_t k = 0; k < 6; ++k) p[k].push_back(v[k]);
    }
    Json out = Json::object();
    for (size_t k = 0; k < 6; ++k) out.set(kMotionParameterNames[k], Json::arrayOf(p[k]));
    return out;
}

// The .bcv's metadata beside its grids: the activity's meaning, the display window, names, provenance.
Json bcvMetadataOf(const PrepContext& c, const Json& provenance) {
    const PrepOptions& o = c.o;
    Json extra = Json::object();
    Json act = Json::object();
    act.set("mode", c.glm ? "events" : "design-free");
    act.set("units", o.units);
    act.set("default_threshold", c.defaultThr);
    act.set("floor_threshold", c.floorThr);
    act.set("threshold_rule", "1.0 x the median noise sigma in the units (z: 1.0), at least the floor; shown only in "
                              "voxels that passed the significance test in clusters");
    act.set("noise_sigma_median", c.noiseMedian);
    if (!o.events.empty()) {
        // The conditions over time, for the players' time stamps: the table's rows with the
        // onsets shifted as the design's are (seconds from the first kept volume).
        Json events = Json::array();
        for (const Event& e : c.events) {
            Json row = Json::object();
            row.set("onset", e.onset);
            row.set("duration", e.duration);
            row.set("trial_type", e.trialType);
            events.push(row);
        }
        act.set("events", events);
    }
    // The steps --fd-censor left out of the estimates (the players mark them).
    act.set("censored", censoredJson(c));
    // Which test made the map, for the players' colour bar legend (docs/prep.md, "Inference").
    act.set("inference", c.inference);
    extra.set("activity", act);
    if (!o.confounds.empty() || o.realign) {
        Json motion = Json::object();
        motion.set("framewise_displacement", c.fdKept.empty() ? Json() : Json::arrayOf(c.fdKept));
        motion.set("fd_censor_mm", o.fdCensor > 0 ? Json(o.fdCensor) : Json());
        motion.set("confound_columns", Json::arrayOf(c.confoundNames));
        // What the players and reports plot: realignment's estimates, else the table's own.
        if (!c.motion.empty()) {
            motion.set("parameters", motionParametersJson(c.motion));
            motion.set("source", "realignment");
        } else if (!c.tableMotion.empty()) {
            motion.set("parameters", motionParametersJson(c.tableMotion));
            motion.set("source", "confounds");
        }
        extra.set("motion", motion);
    }
    Json display = Json::object();
    if (c.hasStruct) display.set("window", Json::arrayOf(std::vector<double>{c.structLo, c.structHi}));
    extra.set("display", display);
    Json names = Json::object();
    names.set("functional", fs::path(o.func).filename().string());
    if (c.hasStruct) names.set("structural", fs::path(o.structural).filename().string());
    extra.set("datasets", names);
    extra.set("provenance", provenance);
    return extra;
}

// --stat-out: the statistic map, float32 on the functional grid (its affine as prep used it).
void writeStatistic(const PrepContext& c) {
    const NiftiHeader& fh = c.func.header;
    NiftiHeader h = makeHeader({c.fd[0], c.fd[1], c.fd[2]}, DataType::Float32);
    setAffine(h, c.fgrid.indexToWorld, fh.sformCode > 0 ? fh.sformCode : 1, fh.qformCode > 0 ? fh.qformCode : 1);
    h.xyztUnits = 2;
    if (c.glm) {
        h.intentCode = 3;  // NIFTI_INTENT_TTEST, its dof in p1
        h.intentP[0] = c.dof;
        h.intentName = "t";
        h.description = "boldcast prep t (largest |t| of the task regressors)";
    } else {
        h.intentCode = 5;  // NIFTI_INTENT_ZSCORE
        h.intentName = "z";
        h.description = "boldcast prep power test as z (chi2, n_eff " + fixed(c.effectiveSamples, 1) + ")";
    }
    const std::vector<float>& map = c.glm ? c.tmap : c.powerZ;
    std::vector<uint8_t> bytes(map.size() * sizeof(float));
    std::memcpy(bytes.data(), map.data(), bytes.size());
    writeNifti(c.o.statOut, NiftiImage(h, std::move(bytes)));
}

// --design-out: the events design as fitted, one column a regressor (task, drift, confounds,
// motion), one row a kept volume; the censored volumes (left out of the fit) in a last 0/1 column.
void writeDesign(const PrepContext& c) {
    const Design& d = c.design;
    std::vector<std::string> names;
    for (size_t k = 0; k < d.taskCount; ++k) names.push_back(k < d.taskNames.size() ? d.taskNames[k] : "task_" + toString(k));
    const size_t drift = d.X.size() - d.taskCount - c.confoundNames.size();
    for (size_t k = 0; k < drift; ++k) names.push_back("drift_" + toString(k));
    for (const std::string& n : c.confoundNames) names.push_back(n);
    std::string text;
    for (size_t k = 0; k < names.size(); ++k) text += (k ? "\t" : "") + names[k];
    text += "\tcensored\n";
    char buf[64];
    for (size_t t = 0; t < c.T; ++t) {
        for (size_t k = 0; k < d.X.size(); ++k) {
            std::snprintf(buf, sizeof buf, "%s%.10g", k ? "\t" : "", d.X[k][t]);
            text += buf;
        }
        text += c.censored[t] ? "\t1\n" : "\t0\n";
    }
    AtomicFile::writeWhole(c.o.designOut, text);
}

// clusters and write: each step is cleaned (significant voxels above the floor,
// in clusters of at least --min-cluster voxels) and encoded in parallel batches,
// then appended in order to every writer. Each writer writes under a temporary
// name until the end.
void stageWrite(PrepContext& c) {
    const PrepOptions& o = c.o;
    const size_t T = c.T;
    const uint64_t V = c.V;
    const NiftiHeader& fh = c.func.header;
    const Json provenance = provenanceOf(c);

    BcvWriteOptions wo;
    wo.brickSize = o.brickSize;
    wo.codec = bcvCodecFromName(o.codec);
    BcvWriter bcv(o.output, wo);
    if (c.hasStruct) bcv.setStructural(c.structural);
    bcv.beginActivity(c.fgrid, static_cast<int64_t>(T), c.tr);
    std::unique_ptr<VdbWriter> vdb;
    if (!o.vdb.empty()) {
        vdb = std::make_unique<VdbWriter>(o.vdb, provenance);
        if (c.hasStruct) vdb->setStructural(c.structural, static_cast<float>(c.structLo));
    }
    std::unique_ptr<AtomicFolder> seqFolder;
    std::unique_ptr<VdbSequenceWriter> seq;
    if (!o.vdbSequence.empty()) {
        seqFolder = std::make_unique<AtomicFolder>(fs::path(o.vdbSequence).lexically_normal().string());
        seq = std::make_unique<VdbSequenceWriter>(seqFolder->path(), provenance);
        if (c.hasStruct) seq->writeStructural(c.structural, static_cast<float>(c.structLo));
    }
    std::unique_ptr<NiftiStreamWriter> actNifti;
    if (!o.activityNifti.empty()) {
        NiftiHeader h = makeHeader({c.fd[0], c.fd[1], c.fd[2], static_cast<int64_t>(T)}, DataType::Float32);
        setAffine(h, c.fgrid.indexToWorld, fh.sformCode > 0 ? fh.sformCode : 1, fh.qformCode > 0 ? fh.qformCode : 1);
        h.pixdim[4] = c.tr;
        h.xyztUnits = 2 | 8;
        h.intentName = o.units;
        h.calMin = static_cast<float>(c.defaultThr);
        h.calMax = static_cast<float>(c.defaultThr * 3);
        h.description = "boldcast prep activity (" + o.units + ")";
        actNifti = std::make_unique<NiftiStreamWriter>(o.activityNifti, h);
    }

    std::vector<uint8_t> shown(V, 0);  // voxels the file shows at some step
    c.progress.total(T);
    const size_t batch = 16;
    std::vector<FloatBuffer> vols(batch);
    std::vector<BcvEncodedStep> encoded(batch);
    std::vector<uint64_t> kept(batch);
    FloatVolume step = (vdb || seq) ? FloatVolume(c.fgrid) : FloatVolume();  // one step for the VDB writers
    for (size_t t0b = 0; t0b < T; t0b += batch) {
        const size_t nb = std::min(batch, T - t0b);
        tbb::parallel_for(size_t(0), nb, [&](size_t b) {
            FloatBuffer& vol = vols[b];
            resizeLarge(vol, static_cast<size_t>(V));
            c.scratch->read(t0b + b, vol.data());
            if (c.activityScale != 1.0)
                for (float& f : vol) f = static_cast<float>(f * c.activityScale);
            if (c.glm) {
                for (uint64_t i = 0; i < V; ++i)
                    if (!c.significant[i] || std::fabs(vol[i]) < c.floorThr) vol[i] = 0.0f;
                kept[b] = static_cast<uint64_t>(std::count_if(vol.begin(), vol.end(), [](float f) { return f != 0.0f; }));
            } else {
                if (!c.significant.empty())
                    for (uint64_t i = 0; i < V; ++i)
                        if (!c.significant[i]) vol[i] = 0.0f;
                kept[b] = clusterCleanup(vol.data(), c.fd, static_cast<float>(c.floorThr), std::max<int64_t>(o.minCluster, 1));
            }
            encoded[b] = bcv.encodeStep(vol.data());
        });
        for (size_t b = 0; b < nb; ++b) {
            const size_t t = t0b + b;
            const double seconds = static_cast<double>(t + c.K) * c.tr;
            c.keptTotal += kept[b];
            if (kept[b])
                for (uint64_t i = 0; i < V; ++i) shown[i] |= vols[b][i] != 0.0f;
            bcv.addEncodedStep(std::move(encoded[b]), seconds);
            if (vdb || seq) {
                std::copy(vols[b].begin(), vols[b].end(), step.voxels.begin());
                if (vdb) vdb->addActivityStep(static_cast<int64_t>(t), seconds, step);
                if (seq) seq->writeStep(static_cast<int64_t>(t), seconds, step);
            }
            if (actNifti) actNifti->writeVolume(vols[b].data());
            c.progress.update(t);
        }
    }

    c.shownCount = static_cast<uint64_t>(std::count(shown.begin(), shown.end(), uint8_t{1}));
    const Json extra = bcvMetadataOf(c, provenance);
    if (!o.statOut.empty()) writeStatistic(c);
    if (!o.designOut.empty()) writeDesign(c);
    if (vdb) vdb->write();
    if (actNifti) actNifti->commit();
    if (seqFolder) seqFolder->commit();
    if (!o.motionOut.empty()) writeMotionTsv(o.motionOut, c.motion, c.motionFd, c.K);
    bcv.finish(extra);
}

struct PrepStage {
    const char* name;      // in the summary's "stages", with its seconds
    const char* label;     // on the progress line
    void (*run)(PrepContext&);
    bool (*applies)(const PrepContext&);
};

bool always(const PrepContext&) { return true; }
bool eventsMode(const PrepContext& c) { return c.glm; }
bool designFree(const PrepContext& c) { return !c.glm; }
bool realigning(const PrepContext& c) { return c.o.realign; }
bool coregistering(const PrepContext& c) { return c.o.coregister && c.hasStruct; }

// The pipeline, in order. A new stage is a function over PrepContext and one
// row here: the loop in runPrep times it and reports its progress. A per-voxel
// step (it sees one series at a time, slab by slab) goes into
// stageTemporalModel / stageGlm instead.
const PrepStage kStages[] = {
    {"read", "reading", stageRead, always},
    {"realign", "realignment", stageRealign, realigning},
    {"coregister", "coregistration", stageCoregister, coregistering},
    {"mask", "mask", stageMask, always},
    {"smoothing_temporal_model", "smoothing + temporal model", stageTemporalModel, designFree},
    {"smoothing_glm", "smoothing + GLM", stageGlm, eventsMode},
    {"significance", "significance", stageSignificance, always},
    {"cleanup_write", "cleanup + writing", stageWrite, always},
};

Json summaryOf(const PrepContext& c, Clock::time_point tStart) {
    const PrepOptions& o = c.o;
    Json summary = Json::object();
    summary.set("output", o.output);
    summary.set("mode", c.glm ? "events" : "design-free");
    summary.set("units", o.units);
    summary.set("timesteps", static_cast<unsigned long long>(c.T));
    summary.set("functional_dims", Json::arrayOf(c.fd));
    summary.set("mask_voxels", static_cast<unsigned long long>(c.maskCount));
    summary.set("nonfinite_voxels", static_cast<unsigned long long>(c.nonFiniteCount));
    summary.set("significant_voxels", static_cast<unsigned long long>(c.significantCount));
    summary.set("shown_voxels", static_cast<unsigned long long>(c.shownCount));
    summary.set("inference", c.inference);
    if (!c.glm) summary.set("power_cut", c.powerCut);
    summary.set("active_voxel_steps", static_cast<unsigned long long>(c.keptTotal));
    summary.set("floor_threshold", c.floorThr);
    summary.set("default_threshold", c.defaultThr);
    summary.set("scratch_on_disk", c.scratch->onDisk());
    summary.set("stages", c.stages);
    summary.set("seconds", seconds(tStart));
    summary.set("peak_rss_bytes", static_cast<unsigned long long>(peakRssBytes()));
    summary.set("functional_bytes", static_cast<unsigned long long>(c.func.header.dataBytes()));
    Json sizes = Json::object();
    sizes.set("bcv", static_cast<unsigned long long>(fileBytes(o.output)));
    if (!o.vdb.empty()) sizes.set("vdb", static_cast<unsigned long long>(fileBytes(o.vdb)));
    if (!o.activityNifti.empty()) sizes.set("activity_nifti", static_cast<unsigned long long>(fileBytes(o.activityNifti)));
    summary.set("sizes", sizes);
    summary.set("confound_columns", Json::arrayOf(c.confoundNames));
    summary.set("censored_volumes", censoredJson(c));
    // null without --fd-censor: nothing was considered for censoring (a report shows n/a, not 0).
    summary.set("censored_fraction", o.fdCensor > 0 ? Json(static_cast<double>(c.censoredSteps.size()) / static_cast<double>(c.T)) : Json());
    summary.set("framewise_displacement", Json::arrayOf(c.fdKept));
    summary.set("realign", o.realign ? c.realignRecord : Json());
    summary.set("coregister", c.coregisterRecord.isNull() ? Json() : c.coregisterRecord);
    summary.set("warnings", c.warnings);
    return summary;
}

}  // namespace

Json runPrep(const PrepOptions& o) {
    validatePrepOptions(o);
    const auto tStart = Clock::now();
    PrepContext c(o);

    // Fail before any work when an output cannot be written.
    checkWritableTarget(o.output, "-o");
    checkWritableTarget(o.vdb, "--vdb");
    checkWritableTarget(o.activityNifti, "--activity-nifti");
    checkWritableTarget(o.motionOut, "--motion-out");
    checkWritableTarget(o.statOut, "--stat-out");
    checkWritableTarget(o.designOut, "--design-out");
    if (!o.vdbSequence.empty()) checkWritableTarget(fs::path(o.vdbSequence).lexically_normal().string(), "--vdb-sequence");

    for (const PrepStage& stage : kStages) {
        if (!stage.applies(c)) continue;
        const auto t0 = Clock::now();
        c.progress.begin(stage.label);
        stage.run(c);
        c.progress.end();
        Json s = Json::object();
        s.set("stage", stage.name);
        s.set("seconds", seconds(t0));
        c.stages.push(s);
    }
    return summaryOf(c, tStart);
}

DiceScore scoreAgainstTruth(const std::string& bcvPath, const std::string& truthNifti, const std::string& eventsTsv,
                            double threshold, double lagSeconds) {
    const auto f = BcvFile::open(bcvPath);
    const NiftiImage truthImg = readNifti(truthNifti);
    const Grid tg = gridOf(truthImg.header);
    if (tg.dims != f->functionalGrid().dims)
        throw FormatError(truthNifti, "dim", "", "the truth map's grid differs from " + bcvPath + "'s functional grid");
    std::vector<float> truth(tg.voxelCount());
    truthImg.valuesToFloat(truth.data(), 0, truth.size());
    const std::vector<Event> events = readEventsTsv(eventsTsv);
    DiceScore s;
    s.threshold = threshold >= 0 ? threshold : f->metadata()["activity"]["default_threshold"].asNumber();
    double inter = 0.0, sizes = 0.0;
    for (int64_t t = 0; t < f->timesteps(); ++t) {
        const double when = f->stepInfo(t).timeSeconds - lagSeconds;
        const bool inTask = std::any_of(events.begin(), events.end(), [&](const Event& e) {
            return when >= e.onset && when < e.onset + e.duration;
        });
        if (!inTask) continue;
        ++s.steps;
        const FloatVolume a = f->stepActivity(t);
        for (size_t i = 0; i < truth.size(); ++i) {
            const int shown = a.voxels[i] >= s.threshold ? 1 : (a.voxels[i] <= -s.threshold ? -1 : 0);
            const int real = truth[i] > 0.5f ? 1 : (truth[i] < -0.5f ? -1 : 0);
            sizes += (shown != 0) + (real != 0);
            inter += shown != 0 && shown == real;
        }
    }
    s.dice = sizes > 0 ? 2.0 * inter / sizes : 0.0;
    return s;
}

}  // namespace boldcast
