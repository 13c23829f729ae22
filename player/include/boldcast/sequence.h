// A rendered sequence, as `boldcast render` and the player's offscreen mode make
// it: the rule that places each frame (the camera orbiting, the time advancing
// and wrapping around the run), the statistics gathered frame by frame, and
// their JSON file.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/raycast.h"

namespace boldcast {

// The first frame's time step must exist in the file (SettingsError naming
// RenderSettings::time); only the frames of a sequence wrap around the run.
void checkStartTime(const RenderSettings& settings, const BcvFile& file);

// Frame f of `frames`: the azimuth and the time step (wrapping around the run's
// `steps`) from those of the first frame.
double sequenceAzimuth(double azimuth0, int f, int frames, double orbitDeg);
int64_t sequenceTime(int64_t time0, int f, int timeStep, int64_t steps);

// The statistics of a rendered sequence, gathered frame by frame.
struct SequenceStats {
    std::vector<double> msPerFrame;
    uint64_t rays = 0, samples = 0, zeroOpacitySamples = 0;
    double visibleFractionSum = 0.0;
    uint64_t pixelsRedrawn = 0, unavoidableSamples = 0;
    int reusedFrames = 0;
    void add(const RenderStats& frame);
};

// Writes `frames`, `width`, `height`, `fps_median`, `ms_per_frame` {min, median,
// max}, `rays`, `samples_total`, `samples_per_ray_mean`, `bricks_visible_fraction`,
// `zero_opacity_samples`, `skip`, `ert`, `pixels_redrawn_fraction`, `reused_frames`,
// `samples_unavoidable` (RenderStats' reuse figures), then the members of `extra` (an object),
// through AtomicFile: under a unique temporary name renamed into place, so
// concurrent writers into one folder never meet. statsJson is the document itself
// (the web player's scripted mode shows it in the page).
Json statsJson(const SequenceStats& stats, int width, int height, bool skip, bool ert, const Json& extra = Json::object());
void writeStatsJson(const std::string& path, const SequenceStats& stats, int width, int height, bool skip, bool ert,
                    const Json& extra = Json::object());

}  // namespace boldcast
