// boldcast-player [IN.bcv] [scene options] [--offscreen --frames N --out DIR --stats-json FILE]:
// the GL player's entry point. Libraries throw; only this catches.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <new>

#include "boldcast/error.h"
#include "boldcast/player_app.h"
#include "boldcast/version.h"
#include "scene_options.h"

int main(int argc, char** argv) {
    CLI::App app{"boldcast-player: interactive 4D fMRI volume rendering with OpenGL 3.3 (docs/player.md)"};
    app.set_version_flag("--version", std::string("boldcast-player ") + BOLDCAST_VERSION);
    boldcast::PlayerOptions player;
    boldcast::cmd::SceneOptions scene;
    app.add_option("input", player.input, "The .bcv to open (or drop one on the window)");
    boldcast::cmd::addSceneOptions(app, scene);
    CLI::Option* offscreen = app.add_flag("--offscreen", player.offscreen,
                                          "Render the --frames sequence in a hidden window (as boldcast render does) and exit");
    app.add_option("--out", player.outDir, "Offscreen: write the frames as DIR/frame_%04d.png")->needs(offscreen);
    // The sequence and its statistics exist only offscreen.
    for (const char* name : {"--frames", "--orbit", "--time-step", "--stats-json"}) app.get_option(name)->needs(offscreen);
    app.add_option("--budget-mb", player.activityBudgetMB, "GPU memory for the activity of all time steps before streaming")
        ->capture_default_str();
    app.add_option("--rate", player.playbackRate, "Playback in time steps per second (default 0: the run's real TR)")
        ->capture_default_str();
    app.add_option("--frame-budget-ms", player.frameBudgetMs,
                   "GPU time per frame above which the resolution drops while the view moves")
        ->capture_default_str();

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    try {
        player.scene = boldcast::cmd::sceneSettings(scene);
        player.stereo = boldcast::cmd::sceneStereo(scene, player.scene);
        if (app.count("--size") > 0) {
            player.windowWidth = player.scene.width;
            player.windowHeight = player.scene.height;
        }
        // Any option of the look means the user chose the scene; none, the first view.
        player.firstView = true;
        for (const char* name : {"--time", "--azimuth", "--elevation", "--zoom", "--pan", "--ortho", "--mode", "--blend",
                                 "--window", "--opacity", "--lut", "--pos-lut", "--neg-lut", "--threshold",
                                 "--activity-opacity", "--clip"})
            if (app.count(name) > 0) player.firstView = false;
        player.frames = scene.frames;
        player.orbitDeg = scene.orbit;
        player.timeStep = scene.timeStep;
        player.statsJson = scene.statsJson;
        return boldcast::runPlayer(player);
    } catch (const boldcast::SettingsError& e) {
        std::fprintf(stderr, "boldcast-player: error: %s\n", boldcast::cmd::flagError(e).what());
        return 1;
    } catch (const boldcast::Error& e) {
        std::fprintf(stderr, "boldcast-player: error: %s\n", e.what());
        return 1;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "boldcast-player: error: out of memory\n");
        return 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "boldcast-player: error: %s\n", e.what());
        return 4;
    }
}
