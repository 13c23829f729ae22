// The scene options that `boldcast render` and `boldcast-player` share (one
// parser, so the same options give the same image in both), bound to the render
// core's settings. The core checks the settings; here the flags are parsed and
// its errors are told under the flags' names.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/raycast.h"
#include "boldcast/stereo.h"

namespace boldcast::cmd {

// The flags as typed; sceneSettings() turns them into RenderSettings.
struct SceneOptions {
    std::string size = "512x512", mode = "combined", blend = "additive";
    std::string window, opacity, lut, posLut, negLut, threshold, pan;  // empty: the default
    std::vector<std::string> clips;
    int64_t time = 0;
    double azimuth = 0.0, elevation = 0.0, zoom = 1.0, activityOpacity = 1.0;
    double step = RenderSettings{}.step, ert = RenderSettings{}.ert;
    bool ortho = false, noErt = false, noSkip = false, noReuse = false;
    std::string stereo = "off";
    double eyeSeparation = kDefaultEyeSeparationMm;
    // A sequence: `frames` images, the camera orbiting `orbit` degrees over them and
    // the time advancing `timeStep` steps per frame; its statistics go to `statsJson`.
    int frames = 1, timeStep = 0;
    double orbit = 0.0;
    std::string statsJson;
};

// Registers --size ... --clip, --activity-opacity, --pan, --stereo, --eye-separation and the sequence options
// (--frames, --orbit, --time-step, --stats-json) on `app`, bound to `options`.
void addSceneOptions(CLI::App& app, SceneOptions& options);

// Parses the options and checks them through the core's checkSettings()
// (errors are FormatErrors naming the flag and its value), and returns the
// settings of the first frame. What needs the file (the start time, the mode
// against the volumes present) the core checks against it: checkStartTime()
// (boldcast/sequence.h) and the renderers, whose SettingsErrors flagError() names.
RenderSettings sceneSettings(const SceneOptions& options);
// --stereo and --eye-separation for the frame sceneSettings() returned, checked by the
// core's checkStereo() (errors name the flag: --size for a size a layout cannot halve).
StereoSettings sceneStereo(const SceneOptions& options, const RenderSettings& frame);

// A SettingsError of the core (RenderSettings::step, GlOptions::activityBudgetMB)
// as the same message under the flag that sets the field (--step, --budget-mb).
FormatError flagError(const SettingsError& e);

}  // namespace boldcast::cmd
