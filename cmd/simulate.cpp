// boldcast simulate -o DIR [--size seed|hcp] [--seed N] [--motion MM] [--coreg-offset MM,DEG]
//                   [--ar1 RHO] [--drift-1f A] [--physio A] [--amp A] [...]
// boldcast simulate --bids DIR --subjects N [--sessions K] [--fmriprep] [--task NAME] [...]
#include <tbb/global_control.h>

#include <cmath>
#include <cstdlib>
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
    double motion = -1.0;  // --motion: both peaks unless --motion-mm / --motion-deg give their own
    std::string coregOffset;
};

// One number of a flag's value: all of the text, finite, 0..30.
double offsetPart(const std::string& text, const std::string& value, const char* what) {
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || !std::isfinite(v))
        throw FormatError("--coreg-offset", "", value, std::string("the ") + what + " is not a number");
    if (v < 0.0 || v > 30.0) throw FormatError("--coreg-offset", "", value, std::string("the ") + what + " must be 0 to 30");
    return v;
}

// "MM,DEG" -> the translation (mm) and rotation (degrees) of the headers' misalignment.
void parseCoregOffset(const std::string& value, SimulateOptions& o) {
    const size_t comma = value.find(',');
    if (comma == std::string::npos || value.find(',', comma + 1) != std::string::npos)
        throw FormatError("--coreg-offset", "", value, "expected MM,DEG (two numbers, one comma)");
    o.coregOffsetMm = offsetPart(value.substr(0, comma), value, "translation (mm)");
    o.coregOffsetDeg = offsetPart(value.substr(comma + 1), value, "rotation (degrees)");
}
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
    sub->add_option("--activation,--amp", c->o.activationPercent, "Peak activation, % signal change (0: a null run, truth all 0)")->capture_default_str();
    sub->add_option("--ar1", c->o.ar1, "AR(1) coefficient over time of the white and coloured noise (-1 < RHO < 1; their sigma stays)")
        ->capture_default_str();
    sub->add_option("--drift-1f", c->o.drift1fPercent, "1/f drift, sigma over the run in % of baseline (half brain-wide, half per voxel)")
        ->capture_default_str();
    sub->add_option("--physio", c->o.physioPercent, "Aliased cardiac and respiratory signal, % of baseline (x3 CSF, x2 near the "
                                                    "superior sagittal sinus, x1 grey, x0.5 white)")
        ->capture_default_str();
    CLI::Option* motion = sub->add_option("--motion", c->motion, "Head motion: peak translation MM mm and peak rotation MM degrees "
                                                                 "(task-correlated); --motion-mm or --motion-deg, when given, sets its own part");
    CLI::Option* motionMm = sub->add_option("--motion-mm", c->o.motionMm, "Peak head translation, mm (task-correlated; 0: still)")->capture_default_str();
    CLI::Option* motionDeg = sub->add_option("--motion-deg", c->o.motionDeg, "Peak head rotation, degrees")->capture_default_str();
    sub->add_option("--motion-edge", c->o.motionEdgeFraction, "Realigned runs keep this fraction of the motion's first-order change at edges")->capture_default_str();
    sub->add_option("--motion-spin-history", c->o.motionSpinHistory, "... and this times |grad I|·|d|²/mm (spin-history-like)")->capture_default_str();
    sub->add_option("--coreg-offset", c->coregOffset, "MM,DEG: write the functional headers (sform and qform) moved by a rigid "
                                                      "misalignment of MM mm and DEG degrees (directions from the seed; each 0..30), "
                                                      "the data unchanged; simulation.json's \"coregistration\" gives the correction");
    sub->add_option("--threads", c->threads, "Worker threads (0: all cores); outputs are identical at any count")->capture_default_str();
    return [c, motion, motionMm, motionDeg]() {
        if (motion->count() > 0) {
            if (!(c->motion >= 0.0) || !std::isfinite(c->motion))
                throw FormatError("--motion", "", toString(c->motion), "must be finite and >= 0");
            if (motionMm->count() == 0) c->o.motionMm = c->motion;
            if (motionDeg->count() == 0) c->o.motionDeg = c->motion;
        }
        if (!c->coregOffset.empty()) parseCoregOffset(c->coregOffset, c->o);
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
