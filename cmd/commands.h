// Each subcommand registers its options on the app and returns the action to run.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace boldcast::cmd {

using Action = std::function<int()>;

Action addInfo(CLI::App& app);
Action addVerify(CLI::App& app);
Action addPrep(CLI::App& app, int argc, char** argv);
Action addSimulate(CLI::App& app);
Action addScore(CLI::App& app);
Action addRender(CLI::App& app);
Action addBids(CLI::App& app, int argc, char** argv);
#if BOLDCAST_HAVE_BENCH
Action addBench(CLI::App& app);
#endif

}  // namespace boldcast::cmd
