// The scene options that `boldcast render` and `boldcast-player` share (one
// parser, so the same options give the same image in both), the rule that
// places each frame of a sequence, and the outputs both write: images and the
// `--stats-json` statistics, each under a temporary name renamed into place.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/raycast.h"

namespace boldcast::cmd {

// The flags as typed; sceneSettings() turns them into RenderSettings.
struct SceneOptions {
    std::string size = "512x512", mode = "combined", blend = "additive";
    std::string window, opacity, lut, posLut, negLut, threshold, pan;  // empty: the default
    std::vector<std::string> clips;
    int64_t time = 0;
    double azimuth = 0.0, elevation = 0.0, zoom = 1.0, activityOpacity = 1.0;
    double step = RenderSettings{}.step, ert = RenderSettings{}.ert;
    bool ortho = false, noErt = false, noSkip = false;
    // A sequence: `frames` images, the camera orbiting `orbit` degrees over them and
    // the time advancing `timeStep` steps per frame; its statistics go to `statsJson`.
    int frames = 1, timeStep = 0;
    double orbit = 0.0;
    std::string statsJson;
};

// Registers --size ... --clip, --activity-opacity, --pan and the sequence options
// (--frames, --orbit, --time-step, --stats-json) on `app`, bound to `options`.
void addSceneOptions(CLI::App& app, SceneOptions& options);

// Validates the options (errors are FormatErrors naming the flag and its value)
// and returns the settings of the first frame. What needs the file (the start
// time, the window, the mode against the volumes present) is checked against it
// by checkStartTime() and the renderer.
RenderSettings sceneSettings(const SceneOptions& options);

// The first frame's time step must exist in the file; only the frames of a
// sequence wrap around the run.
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
    void add(const RenderStats& frame);
};

// Writes `frames`, `width`, `height`, `fps_median`, `ms_per_frame` {min, median,
// max}, `rays`, `samples_total`, `samples_per_ray_mean`, `bricks_visible_fraction`,
// `zero_opacity_samples`, `skip`, `ert`, then the members of `extra` (an object),
// under a temporary name renamed into place.
void writeStatsJson(const std::string& path, const SequenceStats& stats, int width, int height, bool skip, bool ert,
                    const Json& extra = Json::object());

// Writes an image (row 0 at the top) under a temporary name and renames it into
// place. rgbaFloat, when not empty, is written instead of rgba, as floats (for
// .exr and other float formats).
void writeImage(const std::string& path, const std::vector<uint8_t>& rgba, const std::vector<float>& rgbaFloat, int width,
                int height);

}  // namespace boldcast::cmd
