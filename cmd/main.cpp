// boldcast: the command-line entry point. Libraries throw; only this catches.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>
#include <map>

#include "boldcast/error.h"
#include "boldcast/version.h"
#include "commands.h"
#include "scene_options.h"

int main(int argc, char** argv) {
    CLI::App app{"boldcast: fast 4D fMRI volume rendering for weak hardware"};
    app.set_version_flag("--version", std::string("boldcast ") + BOLDCAST_VERSION);
    app.require_subcommand(1);

    std::map<const CLI::App*, boldcast::cmd::Action> actions;
    auto add = [&](auto&& make) {
        const size_t before = app.get_subcommands({}).size();
        boldcast::cmd::Action a = make(app);
        actions[app.get_subcommands({})[before]] = std::move(a);
    };
    add(boldcast::cmd::addInfo);
    add(boldcast::cmd::addVerify);
    add([&](CLI::App& a) { return boldcast::cmd::addPrep(a, argc, argv); });
    add(boldcast::cmd::addSimulate);
    add(boldcast::cmd::addScore);
    add(boldcast::cmd::addRender);
    add([&](CLI::App& a) { return boldcast::cmd::addBids(a, argc, argv); });
#if BOLDCAST_HAVE_BENCH
    add(boldcast::cmd::addBench);
#endif

    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    try {
        for (const CLI::App* sub : app.get_subcommands()) return actions.at(sub)();
        return 2;
    } catch (const boldcast::SettingsError& e) {
        std::fprintf(stderr, "boldcast: error: %s\n", boldcast::cmd::flagError(e).what());
        return 1;
    } catch (const boldcast::Error& e) {
        std::fprintf(stderr, "boldcast: error: %s\n", e.what());
        return 1;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "boldcast: error: out of memory\n");
        return 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "boldcast: error: %s\n", e.what());
        return 4;
    }
}
