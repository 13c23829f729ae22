// boldcast score OUT.bcv --truth truth.nii.gz --events events.tsv [--threshold X] [--json]
#include <iostream>
#include <memory>

#include "boldcast/prep.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {
struct ScoreOptions {
    std::string bcv, truth, events;
    double threshold = -1.0, lag = 6.0;
    bool json = false;
};
}  // namespace

Action addScore(CLI::App& app) {
    auto o = std::make_shared<ScoreOptions>();
    CLI::App* sub = app.add_subcommand("score", "Dice of a .bcv's displayed activity against a simulated truth map (task blocks)");
    sub->add_option("bcv", o->bcv, "The .bcv from prep")->required();
    sub->add_option("--truth", o->truth, "truth.nii.gz from boldcast simulate")->required();
    sub->add_option("--events", o->events, "events.tsv from boldcast simulate")->required();
    sub->add_option("--threshold", o->threshold, "Display threshold (default: the file's)");
    sub->add_option("--lag", o->lag, "Seconds the response lags the blocks")->capture_default_str();
    sub->add_flag("--json", o->json, "Print JSON");
    return [o]() {
        const DiceScore s = scoreAgainstTruth(o->bcv, o->truth, o->events, o->threshold, o->lag);
        if (o->json) {
            Json j = Json::object();
            j.set("dice", s.dice);
            j.set("threshold", s.threshold);
            j.set("task_steps", static_cast<unsigned long long>(s.steps));
            std::cout << j.dump(2) << "\n";
        } else {
            std::cout << "dice " << s.dice << " at threshold " << s.threshold << " over " << s.steps << " task-block steps\n";
        }
        return 0;
    };
}

}  // namespace boldcast::cmd
