// boldcast bench: the skip-vs-no-skip suite (bench/include/boldcast/bench_suite.h),
// written as results.json, results.csv, results.md and charts, the table printed.
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <sstream>

#include "boldcast/bench_report.h"
#include "boldcast/bench_suite.h"
#include "boldcast/error.h"
#include "boldcast/version.h"
#include "commands.h"

namespace boldcast::cmd {

Action addBench(CLI::App& app) {
    auto o = std::make_shared<bench::SuiteOptions>();
    auto backends = std::make_shared<std::string>("cpu,gl");
    o->peersDir = BOLDCAST_PEERS_DIR;
    // Where bench/render_vs_niivue.sh installs niivue's npm packages.
    const char* nv = std::getenv("NIIVUE_DIR");
    const char* cache = std::getenv("XDG_CACHE_HOME");
    const char* home = std::getenv("HOME");
    o->niivueDir = nv && *nv ? nv : (cache && *cache ? std::string(cache) : std::string(home ? home : "") + "/.cache") + "/boldcast-niivue";
    CLI::App* sub = app.add_subcommand("bench", "Skip-vs-no-skip and ERT on/off comparisons over a fixed suite, as tables and charts");
    sub->add_option("--out", o->out, "Folder for results.json, results.csv, results.md and the charts")->required();
    sub->add_flag("--quick", o->quick, "A couple of minutes: the seed and Colin27 datasets only (no HCP-scale run)");
    sub->add_option("--size", o->size, "Image side, pixels")->capture_default_str();
    sub->add_option("--frames", o->frames, "Frames timed per cell after two warm-up frames (the record uses >= 30)")->capture_default_str();
    sub->add_option("--backends", *backends, "cpu, gl or cpu,gl (gl needs a display; under xvfb-run: Mesa llvmpipe)")->capture_default_str();
    sub->add_flag("--peers", o->peers, "Also VTK's CPU and GPU ray casters on their own scenes (python3-vtk9, xvfb) and niivue playing colin27's activity (node, chromium, its npm packages), when installed");
    sub->add_option("--images", o->imagesDir, "Also write every cell's compared image here as raw RGBA (bench/same_images.sh)");
    sub->add_option("--peers-dir", o->peersDir, "Where vtk_volume_fps.py and niivue/ are")->capture_default_str();
    sub->add_option("--niivue-dir", o->niivueDir, "niivue's npm packages (env NIIVUE_DIR; bench/render_vs_niivue.sh installs them)")
        ->capture_default_str();
    return [o, backends]() {
        o->backends.clear();
        std::stringstream list(*backends);
        for (std::string b; std::getline(list, b, ',');) o->backends.push_back(b);
        if (o->backends.empty()) throw FormatError("--backends", "", *backends, "expected cpu and/or gl");
        o->version = BOLDCAST_VERSION;
        o->progress = [](const std::string& line) { std::fprintf(stderr, "bench: %s\n", line.c_str()); };
        const bench::Results r = bench::runSuite(*o);
        const std::vector<std::string> written = bench::writeReport(r, o->out);
        std::cout << bench::markdownReport(r) << "\n";
        for (const std::string& p : written) std::cout << "wrote " << p << "\n";
        return 0;
    };
}

}  // namespace boldcast::cmd
