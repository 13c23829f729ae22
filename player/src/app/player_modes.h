// The two ways runPlayer() runs: the interactive window and the offscreen sequence.
#pragma once

#include "boldcast/player_app.h"

namespace boldcast::app {

int runInteractive(const PlayerOptions& options);
int runOffscreen(const PlayerOptions& options);

}  // namespace boldcast::app
