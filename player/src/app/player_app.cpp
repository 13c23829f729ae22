// runPlayer: the player's own options are checked here, before a window opens (the scene's
// were checked by their parser, cmd/scene_options.h).
#include "boldcast/player_app.h"

#include "boldcast/error.h"
#include "player_modes.h"

namespace boldcast {

int runPlayer(const PlayerOptions& o) {
    if (o.offscreen && o.input.empty())
        throw FormatError("--offscreen", "", "", "needs an input file: boldcast-player IN.bcv --offscreen --frames N ...");
    if (!(o.activityBudgetMB > 0.0) || o.activityBudgetMB > 1e7)
        throw FormatError("--budget-mb", "", toString(o.activityBudgetMB), "must be a size in MB above 0");
    if (!(o.playbackRate >= 0.0) || o.playbackRate > 1000.0)
        throw FormatError("--rate", "", toString(o.playbackRate), "must be 0 (the run's TR) to 1000 time steps per second");
    if (!(o.frameBudgetMs > 0.0) || o.frameBudgetMs > 10000.0)
        throw FormatError("--frame-budget-ms", "", toString(o.frameBudgetMs), "must be above 0 and at most 10000 ms");
    return o.offscreen ? app::runOffscreen(o) : app::runInteractive(o);
}

}  // namespace boldcast
