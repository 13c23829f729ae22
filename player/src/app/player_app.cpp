// runPlayer: the player's own options are checked here, before a window opens (the scene's
// by checkSettings(), which the front end runs first). Errors name the fields.
#include "boldcast/player_app.h"

#include "boldcast/error.h"
#include "boldcast/gl_renderer.h"
#include "player_modes.h"

namespace boldcast {

int runPlayer(const PlayerOptions& o) {
    if (o.offscreen && o.input.empty())
        throw SettingsError("", "PlayerOptions::offscreen", "", "needs an input file: boldcast-player IN.bcv --offscreen --frames N ...");
    GlOptions gl;
    gl.activityBudgetMB = o.activityBudgetMB;
    checkGlOptions(gl);
    if (!(o.playbackRate >= 0.0) || o.playbackRate > 1000.0)
        throw SettingsError("", "PlayerOptions::playbackRate", toString(o.playbackRate),
                            "must be 0 (the run's TR) to 1000 time steps per second");
    if (!(o.frameBudgetMs > 0.0) || o.frameBudgetMs > 10000.0)
        throw SettingsError("", "PlayerOptions::frameBudgetMs", toString(o.frameBudgetMs), "must be above 0 and at most 10000 ms");
    return o.offscreen ? app::runOffscreen(o) : app::runInteractive(o);
}

}  // namespace boldcast
