// boldcast simulate -o DIR [--size seed|hcp] [--seed N] [...]
#include <tbb/global_control.h>

#include <iostream>
#include <memory>

#include "boldcast/error.h"
#include "boldcast/simulate.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {
struct SimulateCli {
    SimulateOptions o;
    std::string out, size = "seed";
    int threads = 0;
};
}  // namespace

Action addSimulate(CLI::App& app) {
    auto c = std::make_shared<SimulateCli>();
    CLI::App* sub = app.add_subcommand("simulate", "Write a deterministic phantom run with known activation (struct, func, events, truth)");
    sub->add_option("-o,--output", c->out, "Output directory")->required();
    sub->add_option("--size", c->size, "seed (64x64x24 x 126, TR 3 s) | hcp (104x104x72 x 1200, TR 0.72 s)")->capture_default_str();
    sub->add_option("--seed", c->o.seed, "Random seed")->capture_default_str();
    sub->add_option("--structural", c->o.structural, "Structural source: a NIfTI path, or 'analytic' (default: Colin27 when installed)");
    sub->add_option("--noise", c->o.noisePercent, "White noise, % of baseline")->capture_default_str();
    sub->add_option("--coloured-noise", c->o.colouredPercent, "Spatially coloured noise, % of baseline")->capture_default_str();
    sub->add_option("--drift", c->o.driftPercent, "Slow drift, % of baseline")->capture_default_str();
    sub->add_option("--activation", c->o.activationPercent, "Peak activation, % signal change")->capture_default_str();
    sub->add_option("--threads", c->threads, "Worker threads (0: all cores); outputs are identical at any count")->capture_default_str();
    return [c]() {
        if (c->size == "seed") c->o.size = SimulateSize::Seed;
        else if (c->size == "hcp") c->o.size = SimulateSize::Hcp;
        else throw FormatError("--size", "", c->size, "expected seed or hcp");
        std::unique_ptr<tbb::global_control> limit;
        if (c->threads > 0)
            limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, static_cast<size_t>(c->threads));
        const SimulatedRun run = simulateRun(c->o);
        for (const std::string& p : writeSimulatedRun(run, c->out)) std::cout << p << "\n";
        return 0;
    };
}

}  // namespace boldcast::cmd
