// Confound regression against the simulator's truth (issue goal; bench/confounds_bench.sh
// runs five seeds of the same): a realigned run whose BOLD carries what task-correlated
// head motion (2 mm / 2 degrees) leaves at edges, with the motion in its confounds table.
#include <catch2/catch.hpp>

#include <string>

#include "boldcast/prep.h"
#include "boldcast/simulate.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

double dice(const std::string& dir, const std::string& name, const std::string& mode, const std::string& strategy) {
    PrepOptions o;
    o.func = dir + "/func.nii.gz";
    o.events = dir + "/events.tsv";
    o.mode = mode;
    o.output = dir + "/" + name + ".bcv";
    o.quiet = true;
    o.progress = false;
    o.realign = false;  // func.nii.gz is the realigned run (as fMRIPrep's): its confounds table describes the motion
    if (!strategy.empty()) {
        o.confounds = dir + "/confounds.tsv";
        o.confoundStrategy = strategy;
    }
    runPrep(o);
    return scoreAgainstTruth(o.output, dir + "/truth.nii.gz", dir + "/events.tsv").dice;
}

}  // namespace

TEST_CASE("confounds: motion24 keeps the motion-free run's Dice where motion left its trace, and beats no regression",
          "[confounds][simulate]") {
    const std::string root = test::scratchDir("confounds_payoff");
    SimulateOptions still;
    still.seed = 1;
    SimulateOptions moved = still;
    moved.motionMm = 2.0;
    moved.motionDeg = 2.0;
    writeSimulatedRun(simulateRun(still), root + "/still");
    writeSimulatedRun(simulateRun(moved), root + "/moved");

    // Events mode: the fit of the task resists the edge residual; motion24 costs little.
    const double eventsStill = dice(root + "/still", "events", "events", "");
    const double events24 = dice(root + "/moved", "events24", "events", "motion24");
    INFO("events mode: still " << eventsStill << ", motion24 " << events24);
    CHECK(eventsStill > 0.8);
    CHECK(events24 >= 0.9 * eventsStill);

    // Design-free mode has no task model: the residual's power swamps the activation
    // unless the motion is regressed out.
    const double freeNone = dice(root + "/moved", "free", "design-free", "");
    const double free24 = dice(root + "/moved", "free24", "design-free", "motion24");
    INFO("design-free mode: no regression " << freeNone << ", motion24 " << free24);
    CHECK(free24 > 2.0 * freeNone);
}
