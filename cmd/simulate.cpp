// boldcast simulate -o DIR [--size seed|hcp] [--seed N] [...]
// boldcast simulate --bids DIR --subjects N [--sessions K] [--fmriprep] [--task NAME] [...]
#include <tbb/global_control.h>

#include <iostream>
#include <memory>

#include "boldcast/error.h"
#include "boldcast/simulate.h"
#include "boldcast/version.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {
struct SimulateCli {
    SimulateOptions o;
    std::string out, bids, size = "seed", task = "motor";
    int subjects = 1, sessions = 1;
    bool fmriprep = false;
    int threads = 0;
};
}  // namespace

Action addSimulate(CLI::App& app) {
    auto c = std::make_shared<SimulateCli>();
    CLI::App* sub = app.add_subcommand("simulate", "Write a deterministic phantom run with known activation (struct, func, events, truth), or a BIDS dataset of them");
    CLI::Option* output = sub->add_option("-o,--output", c->out, "Output directory (one run)");
    CLI::Option* bids = sub->add_option("--bids", c->bids, "Write a raw BIDS dataset of simulated runs to this directory instead");
    output->excludes(bids);
    sub->add_option("--subjects", c->subjects, "--bids: participants (sub-01 ...)")->capture_default_str();
    sub->add_option("--sessions", c->sessions, "--bids: sessions per participant (more than 1: ses-01 ...)")->capture_default_str();
    sub->add_option("--task", c->task, "--bids: the task label")->capture_default_str();
    sub->add_flag("--fmriprep", c->fmriprep, "--bids: also derivatives/fmriprep/ (realigned runs, masks, confounds)");
    sub->add_option("--size", c->size, "seed (64x64x24 x 126, TR 3 s) | hcp (104x104x72 x 1200, TR 0.72 s)")->capture_default_str();
    sub->add_option("--seed", c->o.seed, "Random seed")->capture_default_str();
    sub->add_option("--structural", c->o.structural, "Structural source: a NIfTI path, or 'analytic' (default: Colin27 when installed)");
    sub->add_option("--noise", c->o.noisePercent, "White noise, % of baseline")->capture_default_str();
    sub->add_option("--coloured-noise", c->o.colouredPercent, "Spatially coloured noise, % of baseline")->capture_default_str();
    sub->add_option("--drift", c->o.driftPercent, "Slow drift, % of baseline")->capture_default_str();
    sub->add_option("--activation", c->o.activationPercent, "Peak activation, % signal change")->capture_default_str();
    sub->add_option("--motion-mm", c->o.motionMm, "Peak head translation, mm (task-correlated; 0: still)")->capture_default_str();
    sub->add_option("--motion-deg", c->o.motionDeg, "Peak head rotation, degrees")->capture_default_str();
    sub->add_option("--motion-edge", c->o.motionEdgeFraction, "Realigned runs keep this fraction of the motion's first-order change at edges")->capture_default_str();
    sub->add_option("--motion-spin-history", c->o.motionSpinHistory, "... and this times |grad I|·|d|²/mm (spin-history-like)")->capture_default_str();
    sub->add_option("--threads", c->threads, "Worker threads (0: all cores); outputs are identical at any count")->capture_default_str();
    return [c]() {
        if (c->size == "seed") c->o.size = SimulateSize::Seed;
        else if (c->size == "hcp") c->o.size = SimulateSize::Hcp;
        else throw FormatError("--size", "", c->size, "expected seed or hcp");
        std::unique_ptr<tbb::global_control> limit;
        if (c->threads > 0)
            limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(c->threads));
        if (c->out.empty() == c->bids.empty()) throw Error("simulate: give -o DIR (one run) or --bids DIR (a dataset)");
        if (c->bids.empty() && (c->subjects != 1 || c->sessions != 1 || c->fmriprep || c->task != "motor"))
            throw Error("simulate: --subjects, --sessions, --task and --fmriprep need --bids DIR");
        if (!c->bids.empty()) {
            SimulateBidsOptions b;
            b.run = c->o;
            b.directory = c->bids;
            b.subjects = c->subjects;
            b.sessions = c->sessions;
            b.task = c->task;
            b.fmriprep = c->fmriprep;
            b.version = BOLDCAST_VERSION;
            for (const std::string& p : writeSimulatedBids(b)) std::cout << p << "\n";
            return 0;
        }
        const SimulatedRun run = simulateRun(c->o);
        for (const std::string& p : writeSimulatedRun(run, c->out)) std::cout << p << "\n";
        return 0;
    };
}

}  // namespace boldcast::cmd
