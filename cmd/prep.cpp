// boldcast prep --func F.nii.gz [--struct S] [--events E.tsv] [--mask M] -o OUT.bcv [...]
#include <tbb/global_control.h>

#include <iostream>
#include <memory>

#include "boldcast/error.h"
#include "boldcast/prep.h"
#include "boldcast/scene_text.h"
#include "boldcast/text.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {
struct PrepCli {
    PrepOptions o;
    int threads = 0;
    bool json = false;
    std::string window;
    std::string confoundColumns;  // a,b,... (split in the action, so an empty name is an error, not dropped)
};

}  // namespace

// "a,b,c" -> {a, b, c} for --confound-columns; an empty name is an error naming the flag.
std::vector<std::string> confoundColumnList(const std::string& text) {
    std::vector<std::string> names;
    size_t start = 0;
    while (true) {
        const size_t comma = text.find(',', start);
        const std::string name = trimmed(text.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
        if (name.empty()) throw FormatError("--confound-columns", "", text, "an empty column name");
        names.push_back(name);
        if (comma == std::string::npos) return names;
        start = comma + 1;
    }
}

// prep's model and output options, shared with `boldcast bids` (which passes them to every run).
void addPrepModelOptions(CLI::App& sub, PrepOptions& o) {
    sub.add_option("--skip-volumes", o.skipVolumes, "Drop the first K volumes")->capture_default_str();
    sub.add_option("--highpass", o.highpass, "FSL-style high-pass cutoff in seconds instead of polynomial detrending");
    sub.add_option("--fwhm", o.fwhm, "Spatial Gaussian smoothing FWHM in mm (0: off)")->capture_default_str();
    sub.add_option("--tsigma", o.tsigma, "Temporal Gaussian sigma in volumes (0: off; design-free mode)")->capture_default_str();
    sub.add_option("--baseline", o.baseline, "median | mean | first:N | rest")->capture_default_str();
    sub.add_option("--units", o.units, "z | psc | diff")->capture_default_str();
    sub.add_option("--min-cluster", o.minCluster, "Smallest cluster kept, in functional voxels (26-connected)")->capture_default_str();
    sub.add_option("--t-threshold", o.tThreshold, "Events mode: |t| threshold")->capture_default_str();
    sub.add_option("--power-z", o.powerZ, "Design-free mode: the power test's cut as a z (one-sided p of that z; 0: no test)")->capture_default_str();
    sub.add_option("--ar-order", o.arOrder, "Noise autocorrelation model AR(N): events mode prewhitens (GLS), design-free takes "
                                            "its noise scale and effective samples from it (0: white noise; default 1 in events "
                                            "mode, 2 design-free; -1 asks for that default)");
    sub.add_option("--ar-fwhm", o.arFwhm, "Events mode: smoothing of the autocorrelation estimates within tissue, FWHM mm (0: per voxel)")->capture_default_str();
    sub.add_option("--p-threshold", o.pThreshold, "Voxelwise p threshold (two-sided t in events mode; the power test design-free) "
                                                  "instead of --t-threshold / --power-z");
    sub.add_option("--fdr", o.fdr, "Benjamini-Hochberg false discovery rate Q over the mask, instead of a voxelwise threshold");
    sub.add_option("--cluster-p", o.clusterP, "Events mode: keep clusters (at the voxelwise threshold) with family-wise p below P, "
                                              "by sign-flip permutation of the whitened residuals");
    sub.add_option("--permutations", o.permutations, "--cluster-p: the number of sign flips (the first is the data as they are)")->capture_default_str();
    sub.add_option("--seed", o.seed, "--cluster-p: the sign flips' seed (results are identical at any thread count)")->capture_default_str();
    sub.add_flag("--realign,!--no-realign", o.realign,
                 "Rigid realignment of the volumes (default on; --no-realign for runs already realigned, as fMRIPrep's)");
    sub.add_option("--realign-ref", o.realignRef, "Realignment reference: first | mean | N (a kept volume)")->capture_default_str();
    sub.add_option("--realign-interp", o.realignInterp, "Realignment interpolation: linear | cubic")->capture_default_str();
    sub.add_option("--motion-regressors", o.motionRegressors,
                   "Realignment's estimates as regressors: none | 6 | 24 (default: 6 in events mode, none design-free)");
    sub.add_flag("--coregister,!--trust-headers", o.coregister,
                 "Coregister the functional mean to --struct by mutual information (default on; --trust-headers: the headers align them)");
    sub.add_option("--brick-size", o.brickSize, "Brick edge in voxels for empty-space skipping")->capture_default_str();
    sub.add_option("--codec", o.codec, "Activity compression in the .bcv: none | lz4 | zstd")->capture_default_str();
}

Action addPrep(CLI::App& app, int argc, char** argv) {
    auto c = std::make_shared<PrepCli>();
    PrepOptions& o = c->o;
    CLI::App* sub = app.add_subcommand("prep", "Compute activity over time and write the packed .bcv (and .vdb, activity NIfTI)");
    sub->add_option("--func", o.func, "Functional run (4D NIfTI)")->required();
    sub->add_option("--struct", o.structural, "Structural volume (NIfTI); optional");
    sub->add_option("--events", o.events, "BIDS events.tsv (onset, duration, trial_type): fit a task model");
    sub->add_option("--mask", o.mask, "Brain mask on the functional or structural grid (default: automatic)");
    sub->add_option("-o,--output", o.output, "Output .bcv")->required();
    sub->add_option("--vdb", o.vdb, "Also write one .vdb with all grids");
    sub->add_option("--vdb-sequence", o.vdbSequence, "Also write DIR/structural.vdb + DIR/activity_0001.vdb ... (animated volume)");
    sub->add_option("--activity-nifti", o.activityNifti, "Also write the displayed activity as float32 4D NIfTI");
    sub->add_option("--stat-out", o.statOut, "Also write the statistic map as float32 NIfTI: t (events), the power test's z (design-free)");
    sub->add_option("--design-out", o.designOut, "Events mode: also write the design as fitted, a column a regressor (TSV)");
    sub->add_option("--mode", o.mode, "events | design-free (default: events when --events is given)");
    addPrepModelOptions(*sub, o);
    sub->add_option("--tr", o.tr, "TR in seconds (default: from the header)");
    sub->add_option("--polort", o.polort, "Detrending polynomial order (default: 1 + floor(run / 150 s), AFNI's rule)");
    sub->add_option("--floor", o.floorThreshold, "Per-step floor threshold (default: 1 noise sigma in the units; events mode 0)");
    sub->add_option("--confounds", o.confounds, "Confounds table (fMRIPrep's desc-confounds_timeseries.tsv, one row a volume)");
    sub->add_option("--confound-columns", c->confoundColumns, "Confounds to regress out, by column name: a,b,...");
    sub->add_option("--confound-strategy", o.confoundStrategy, "Confounds to regress out: motion6 | motion24 | acompcor | wm-csf");
    sub->add_option("--motion-out", o.motionOut, "Write realignment's estimates as a confounds TSV (trans_x .. rot_z, framewise_displacement)");
    sub->add_option("--fd-censor", o.fdCensor, "Leave volumes with framewise displacement above MM out of the estimates (0: off)");
    sub->add_option("--struct-window", c->window, "Structural display window LO,HI (default: 0.5 / 99.5 percentiles)");
    sub->add_option("--threads", c->threads, "Worker threads (0: all cores); outputs are identical at any count")->capture_default_str();
    sub->add_flag("--quiet", o.quiet, "No progress, no warnings on stderr");
    sub->add_flag("--json", c->json, "Print a JSON summary (stage times, peak memory, sizes)");
    for (int i = 0; i < argc; ++i) o.commandLine.emplace_back(argv[i]);
    return [c]() {
        if (c->threads < 0) throw FormatError("--threads", "", toString(c->threads), "must be >= 0");
        if (!c->window.empty()) {
            const std::vector<double> w = parseNumbers(c->window, "--struct-window", 2, 2);
            c->o.structWindowLo = w[0];
            c->o.structWindowHi = w[1];
        }
        if (!c->confoundColumns.empty()) c->o.confoundColumns = confoundColumnList(c->confoundColumns);
        std::unique_ptr<tbb::global_control> limit;
        if (c->threads > 0)
            limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(c->threads));
        // The thread count is not an input of the result; keep it out of the provenance.
        std::vector<std::string> cl;
        for (size_t i = 0; i < c->o.commandLine.size(); ++i) {
            if (c->o.commandLine[i] == "--threads") {
                ++i;
                continue;
            }
            if (c->o.commandLine[i].rfind("--threads=", 0) == 0 || c->o.commandLine[i] == "--quiet" || c->o.commandLine[i] == "--json") continue;
            cl.push_back(c->o.commandLine[i]);
        }
        c->o.commandLine = cl;
        const Json summary = runPrep(c->o);
        if (c->json) std::cout << summary.dump(2) << "\n";
        else if (!c->o.quiet) std::cerr << "prep: wrote " << c->o.output << " in " << summary["seconds"].asNumber() << " s\n";
        return 0;
    };
}

}  // namespace boldcast::cmd
