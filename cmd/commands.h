// Each subcommand registers its options on the app and returns the action to run.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace boldcast {
struct PrepOptions;
}

namespace boldcast::cmd {

using Action = std::function<int()>;

Action addInfo(CLI::App& app);
Action addVerify(CLI::App& app);
Action addPrep(CLI::App& app, int argc, char** argv);
// prep's model and output flags (smoothing, baseline, units, thresholds, bricks, codec) on `sub`.
void addPrepModelOptions(CLI::App& sub, PrepOptions& o);
// "a,b,c" -> {a, b, c} for --confound-columns; an empty name is a FormatError naming the flag.
std::vector<std::string> confoundColumnList(const std::string& text);
Action addSimulate(CLI::App& app);
Action addScore(CLI::App& app);
Action addRender(CLI::App& app);
Action addBids(CLI::App& app, int argc, char** argv);
#if BOLDCAST_HAVE_BENCH
Action addBench(CLI::App& app);
#endif

}  // namespace boldcast::cmd
