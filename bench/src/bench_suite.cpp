// The suite of `boldcast bench` (see bench_suite.h). The parent process only
// orchestrates: every dataset, prep run and backend runs in a child of its own
// (fork before any thread pool or GL context exists here), so that peak memory is
// measured per step and one failing step is reported by name.
#include "boldcast/bench_suite.h"

#if BOLDCAST_BENCH_GL
#include <GLFW/glfw3.h>
#include <GL/glcorearb.h>
#endif
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <thread>
#include <utility>

#include "bench_scenes.h"
#include "boldcast/affine.h"
#include "boldcast/atomic_file.h"
#include "boldcast/bcv.h"
#include "boldcast/error.h"
#if BOLDCAST_BENCH_GL
#include "boldcast/gl_renderer.h"
#include "boldcast/gl_stereo.h"
#endif
#include "boldcast/nifti.h"
#include "boldcast/prep.h"
#include "boldcast/raycast.h"
#include "boldcast/simulate.h"
#include "boldcast/stereo.h"

namespace boldcast::bench {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Frames timed per cell in the record; and in --quick, GL's counting pass renders every
// sixth of them (and the last, whose image is compared), not all.
constexpr int kRecordFrames = 30, kQuickCountEvery = 6;

double secondsSince(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string cpuModel() {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("model name", 0) == 0) {
            const auto colon = line.find(':');
            return colon == std::string::npos ? line : line.substr(line.find_first_not_of(" \t", colon + 1));
        }
    return "unknown CPU";
}

std::string isoDate() {
    const std::time_t now = std::time(nullptr);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
    return buf;
}

std::string slurp(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

// Runs fn in a child process: its wall time and peak resident memory. A child that
// throws or dies is an Error naming `what` and the child's message or signal.
struct ChildRun {
    double seconds = 0, peakMB = 0;
};
ChildRun inChild(const std::string& what, const std::string& scratch, const std::function<void()>& fn) {
    const std::string errFile = scratch + "/.child-error";
    std::remove(errFile.c_str());
    std::fflush(stdout);
    std::fflush(stderr);
    const auto t0 = Clock::now();
    const pid_t pid = fork();
    if (pid < 0) throw Error(what + ": cannot start a child process");
    if (pid == 0) {
        int rc = 0;
        try {
            fn();
        } catch (const std::exception& e) {
            std::ofstream(errFile) << e.what();
            rc = 1;
        }
        std::fflush(stdout);
        std::fflush(stderr);
        _exit(rc);
    }
    int status = 0;
    struct rusage ru {};
    if (wait4(pid, &status, 0, &ru) < 0) throw Error(what + ": lost its child process");
    ChildRun r;
    r.seconds = secondsSince(t0);
    r.peakMB = static_cast<double>(ru.ru_maxrss) / 1024.0;  // Linux: kilobytes
    if (WIFSIGNALED(status)) throw Error(what + ": killed by signal " + std::to_string(WTERMSIG(status)));
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
        const std::string msg = slurp(errFile);
        throw Error(what + ": " + (msg.empty() ? "failed (exit " + std::to_string(WEXITSTATUS(status)) + ")" : msg));
    }
    return r;
}

// The wall time of `gzip -dc FILE > /dev/null`: plain decompression, the floor of any reader.
double gunzipSeconds(const std::string& path) {
    std::string quoted = "'";
    for (const char ch : path) quoted += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
    quoted += "'";
    const auto t0 = Clock::now();
    if (std::system(("gzip -dc -- " + quoted + " > /dev/null").c_str()) != 0) throw Error(path + ": gzip -dc failed");
    return secondsSince(t0);
}

// Colin27 resampled (trilinear) to the research's 256×256×128 structural grid over the same box.
void writeSeedStructural(const std::string& path) {
    const NiftiImage ch2 = readNifti("/usr/share/mricron/templates/ch2.nii.gz");
    const std::array<int64_t, 3> n = {ch2.header.dims[0], ch2.header.dims[1], ch2.header.dims[2]};
    std::vector<float> src(ch2.voxelCount());
    ch2.valuesToFloat(src.data(), 0, src.size());
    const std::array<int64_t, 3> m = {256, 256, 128};
    // Target index i maps to source index (i + ½)·n/m − ½: the two boxes coincide.
    Mat4 s = identity4();
    for (size_t a = 0; a < 3; ++a) {
        s[a][a] = static_cast<double>(n[a]) / static_cast<double>(m[a]);
        s[a][3] = 0.5 * s[a][a] - 0.5;
    }
    std::vector<uint8_t> out(static_cast<size_t>(m[0] * m[1] * m[2]));
    auto at = [&](int64_t i, int64_t j, int64_t k) {
        i = std::clamp<int64_t>(i, 0, n[0] - 1);
        j = std::clamp<int64_t>(j, 0, n[1] - 1);
        k = std::clamp<int64_t>(k, 0, n[2] - 1);
        return src[static_cast<size_t>(i + n[0] * (j + n[1] * k))];
    };
    for (int64_t k = 0; k < m[2]; ++k)
        for (int64_t j = 0; j < m[1]; ++j)
            for (int64_t i = 0; i < m[0]; ++i) {
                const double x = s[0][0] * static_cast<double>(i) + s[0][3], y = s[1][1] * static_cast<double>(j) + s[1][3],
                             z = s[2][2] * static_cast<double>(k) + s[2][3];
                const int64_t x0 = static_cast<int64_t>(std::floor(x)), y0 = static_cast<int64_t>(std::floor(y)),
                              z0 = static_cast<int64_t>(std::floor(z));
                const double fx = x - static_cast<double>(x0), fy = y - static_cast<double>(y0), fz = z - static_cast<double>(z0);
                double v = 0;
                for (int c = 0; c < 8; ++c) {
                    const double w = (c & 1 ? fx : 1 - fx) * (c & 2 ? fy : 1 - fy) * (c & 4 ? fz : 1 - fz);
                    v += w * at(x0 + (c & 1), y0 + ((c >> 1) & 1), z0 + ((c >> 2) & 1));
                }
                out[static_cast<size_t>(i + m[0] * (j + m[1] * k))] = static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L));
            }
    NiftiHeader h = makeHeader({m[0], m[1], m[2]}, DataType::UInt8);
    setAffine(h, multiply(ch2.header.bestAffine(), s), 1, 1);
    writeNifti(path, NiftiImage(std::move(h), std::move(out)));
}

struct Scene {
    std::string name;
    RenderSettings settings;
    bool advanceTime = false;
    // The camera still, one time step per frame: measured with reuse and skipping each
    // on and off (ERT on) instead of skipping × ERT.
    bool still = false;
    StereoSettings stereo;  // a stereo pair at the same total pixel count (off: mono)
};

// The name of the scene that measures reuse.
const char* const kStillScene = "playing, camera still";

std::vector<Scene> scenesFor(const std::string& dataset, const BcvFile& file, int size) {
    RenderSettings base;
    base.width = base.height = size;
    std::vector<Scene> out;
    auto add = [&](const std::string& name, auto&& edit, bool advance, bool still = false, StereoLayout stereo = StereoLayout::Off) {
        Scene sc{name, base, advance, still, {}};
        sc.stereo.layout = stereo;
        edit(sc.settings);
        out.push_back(sc);
    };
    if (dataset == "ch2") {
        // The VTK peer's two scenes on Colin27 alone (bench_scenes.h).
        const double hi = file.metadata()["structural"]["value_range"][1].asNumber();
        add("VTK peer's translucent ramp", [&](RenderSettings& s) {
            s.windowLo = 0;
            s.windowHi = hi;
            s.tf = parseTf(kTranslucentTf);
        }, false);
        add("VTK peer's opaque bump", [&](RenderSettings& s) {
            s.windowLo = 0;
            s.windowHi = hi;
            s.tf = parseTf(kOpaqueTf);
        }, false);
        return out;
    }
    add("opaque", [](RenderSettings& s) {
        s.mode = shared::kModeStructural;
        s.tf = presetTf("skin");
    }, false);
    add("translucent", [](RenderSettings& s) {
        s.mode = shared::kModeStructural;
        s.tf = presetTf("translucent");
    }, false);
    if (file.timesteps() > 0) add("combined, time advancing", [](RenderSettings&) {}, true);
    // How people watch a run: the camera still (an oblique view of the whole head, the
    // defaults otherwise), the time running.
    if (file.timesteps() > 0)
        add(kStillScene, [](RenderSettings& s) {
            s.camera.azimuthDeg = -60;
            s.camera.elevationDeg = 15;
        }, true, true);
    // The same as a side-by-side pair (each eye half the width, 64 mm apart): the pixels of
    // the mono frame, two views to reuse.
    if (file.timesteps() > 0)
        add(std::string(kStillScene) + ", stereo side by side", [](RenderSettings& s) {
            s.camera.azimuthDeg = -60;
            s.camera.elevationDeg = 15;
        }, true, true, StereoLayout::SideBySide);
    add("MIP", [](RenderSettings& s) { s.mode = shared::kModeMip; }, false);
    return out;
}

// boldcast prep of func + structural into `bcv`, silently (and the displayed activity as
// NIfTI too when `activityNifti` is given).
void prepQuietly(const std::string& func, const std::string& structural, const std::string& bcv, const std::string& activityNifti = "") {
    PrepOptions po;
    po.func = func;
    po.structural = structural;
    po.output = bcv;
    po.activityNifti = activityNifti;
    po.quiet = true;
    po.progress = false;
    runPrep(po);
}

double percentile(std::vector<double> v, double p) {
    std::sort(v.begin(), v.end());
    const double pos = p * static_cast<double>(v.size() - 1);
    const size_t i = static_cast<size_t>(pos);
    const double f = pos - static_cast<double>(i);
    return i + 1 < v.size() ? v[i] * (1 - f) + v[i + 1] * f : v[i];
}

// How the suite drives one backend. `draw` renders a frame (a stereo pair when the scene's
// stereo is on) into `image` and returns its milliseconds; with `stats`, it also counts
// its rays and samples. A backend whose
// counting costs nothing (the CPU renderer always counts) fills `stats` from the timed
// frames themselves; one whose counting changes its timing (GL counts through a
// program of its own) leaves `stats` alone and is counted by `count` in a second pass
// over every `countEvery`-th of the same frames and the last.
struct Backend {
    std::function<double(const RenderSettings&, const StereoSettings&, uint8_t* image, RenderStats* stats)> draw;
    bool drawCounts = false;
    std::function<void(const RenderSettings&, const StereoSettings&, uint8_t* image, RenderStats& stats)> count;
    int countEvery = 1;
};

// One backend's frames of a scene in one configuration; `last` gets the last frame's image.
// A cell's sample counts over its counted frames (drawCounts backends only: 0 otherwise).
struct Counts {
    uint64_t samples = 0, unavoidable = 0;
};

Cell measure(const Scene& sc, bool skip, bool ert, bool reuse, int frames, int64_t steps, const Backend& b, std::vector<uint8_t>& last,
             Counts& counts) {
    RenderSettings s = sc.settings;
    s.skip = skip;
    s.useErt = ert;
    s.reuse = reuse;
    // Frame f of the timed ones, the two warm-up frames f = -2 and -1 before them on the
    // same path (so that no timed frame repeats the one before: a repeat is a copy when
    // reusing): orbiting, or still with every frame a new time step.
    auto frame = [&](int f) {
        const int64_t t = ((f % steps) + steps) % steps;
        if (sc.still) {
            s.time = t;
            return s;
        }
        s.camera.azimuthDeg = 360.0 * f / frames;
        if (sc.advanceTime) s.time = t;
        return s;
    };
    std::vector<uint8_t> scratch(last.size());
    std::vector<double> ms;
    uint64_t rays = 0, samples = 0, unavoidable = 0, drawn = 0;
    double visible = 0;
    int counted = 0;
    const auto add = [&](const RenderStats& st) {
        rays += st.rays;
        samples += st.samples;
        unavoidable += st.unavoidableSamples;
        visible += st.bricksVisibleFraction;
        ++counted;
    };
    for (int f = -2; f < frames; ++f) {
        RenderStats st;
        const bool timed = f >= 0;
        const double t = b.draw(frame(f), sc.stereo, (f == frames - 1 ? last : scratch).data(), timed ? &st : nullptr);
        if (!timed) continue;
        ms.push_back(t);
        drawn += st.pixelsRedrawn;
        if (b.drawCounts) add(st);
    }
    if (!b.drawCounts)
        for (int f = 0; f < frames; ++f) {
            if (f % b.countEvery != 0 && f != frames - 1) continue;
            RenderStats st;
            b.count(frame(f), sc.stereo, (f == frames - 1 ? last : scratch).data(), st);
            add(st);
        }
    Cell c;
    c.scene = sc.name;
    c.skip = skip;
    c.ert = ert;
    c.width = s.width;
    c.height = s.height;
    c.frames = frames;
    c.msMedian = percentile(ms, 0.5);
    c.msMin = *std::min_element(ms.begin(), ms.end());
    c.msMax = *std::max_element(ms.begin(), ms.end());
    c.msP10 = percentile(ms, 0.1);
    c.msP90 = percentile(ms, 0.9);
    c.fpsMedian = c.msMedian > 0 ? 1000.0 / c.msMedian : 0;
    c.samplesPerRay = rays ? static_cast<double>(samples) / static_cast<double>(rays) : 0;
    c.visibleBrickFraction = visible / counted;
    c.reuse = reuse;
    c.pixelsRedrawnFraction = static_cast<double>(drawn) / (static_cast<double>(s.width) * s.height * frames);
    c.idealSpeedup = 0;  // (sceneCells fills it in for the still scene's reusing cells)
    counts.samples = b.drawCounts ? samples : 0;
    counts.unavoidable = b.drawCounts ? unavoidable : 0;
    return c;
}

// Fills the baseline comparisons of the cells of one scene (the last four: baseline first).
void compare(std::vector<Cell>& cells, size_t first, const std::vector<std::vector<uint8_t>>& images) {
    const Cell& b = cells[first];
    for (size_t i = first; i < cells.size(); ++i) {
        Cell& c = cells[i];
        c.speedup = c.msMedian > 0 ? b.msMedian / c.msMedian : 0;
        c.sampleReduction = c.samplesPerRay > 0 ? b.samplesPerRay / c.samplesPerRay : 0;
        const auto& x = images[i - first];
        const auto& y = images[0];
        int worst = 0;
        double sum = 0;
        for (size_t k = 0; k < x.size(); ++k) {
            const int d = std::abs(int(x[k]) - int(y[k]));
            worst = std::max(worst, d);
            sum += d;
        }
        c.maxAbsDiff = worst;
        c.meanAbsDiff = x.empty() ? 0 : sum / static_cast<double>(x.size());
    }
}

// (skip, ERT, reuse) per cell of a scene, the baseline first: skipping × ERT for the
// orbits, reuse × skipping (ERT on) for the still scene.
struct Config {
    bool skip, ert, reuse;
};
constexpr std::array<Config, 4> kConfigs = {{{false, false, true}, {true, false, true}, {false, true, true}, {true, true, true}}};
std::string onOff(bool on) { return on ? "on" : "off"; }

constexpr std::array<Config, 4> kStillConfigs = {{{false, true, false}, {true, true, false}, {false, true, true}, {true, true, true}}};

// A cell's image under a name made of its backend, dataset, scene and configuration.
void writeCellImage(const std::string& dir, const Cell& c, const std::vector<uint8_t>& rgba) {
    std::string name = c.backend + "_" + c.dataset + "_";
    for (const char ch : c.scene) name += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '-';
    name += "_skip" + std::to_string(c.skip) + "_ert" + std::to_string(c.ert) + ".rgba";
    fs::create_directories(dir);
    AtomicFile f(dir + "/" + name);
    f.write(rgba.data(), rgba.size());
    f.commit();
}

// Every scene of a dataset in the four configurations on one backend.
void sceneCells(const std::string& backend, const std::string& dataset, const BcvFile& file, const SuiteOptions& o, const Backend& b,
                Results& r) {
    const int64_t steps = std::max<int64_t>(1, file.timesteps());
    for (const Scene& sc : scenesFor(dataset, file, o.size)) {
        const size_t first = r.cells.size();
        std::vector<std::vector<uint8_t>> images;
        std::vector<Counts> counts;
        for (const Config& cfg : sc.still ? kStillConfigs : kConfigs) {
            std::vector<uint8_t> last(static_cast<size_t>(o.size) * o.size * 4);
            counts.emplace_back();
            Cell c = measure(sc, cfg.skip, cfg.ert, cfg.reuse, o.frames, steps, b, last, counts.back());
            c.dataset = dataset;
            c.backend = backend;
            r.cells.push_back(c);
            images.push_back(last);
        }
        compare(r.cells, first, images);
        // The still scene: each reusing cell's ideal, the samples of the full redraw with the
        // same skipping (the same frames) over those the reusing one could not avoid; and the
        // speed-up of reuse alone, against that ideal.
        if (sc.still)
            for (size_t k = 0; k < 2; ++k) {
                const Counts& full = counts[k];
                const Counts& reuse = counts[k + 2];
                Cell& c = r.cells[first + 2 + k];
                const Cell& f = r.cells[first + k];
                c.idealSpeedup =
                    full.samples > 0 && reuse.unavoidable > 0 ? static_cast<double>(full.samples) / static_cast<double>(reuse.unavoidable) : 0.0;
                r.metrics.push_back({"reuse_speedup_" + backend + "_" + dataset + (sc.stereo.on() ? "_sbs" : "") + (c.skip ? "_skip" : "_noskip"),
                                     backend + ", " + dataset + ", " + sc.name + ", skipping " + onOff(c.skip) +
                                         ": ms/frame with reuse off over on (medians)",
                                     c.msMedian > 0 ? f.msMedian / c.msMedian : 0.0, "×", c.idealSpeedup,
                                     c.idealSpeedup > 0 ? "the ideal: the samples no reuse rule can avoid" : ""});
            }
        if (!o.imagesDir.empty())
            for (size_t i = 0; i < images.size(); ++i) writeCellImage(o.imagesDir, r.cells[first + i], images[i]);
        if (o.progress) o.progress("  " + backend + " " + dataset + ": " + sc.name + " done");
    }
}

// The frame that open-to-first-frame times: the default view of the dataset (ch2 has
// no activity, so structural), size² pixels, on either renderer.
template <class Renderer>
void renderFirstFrame(Renderer& renderer, const std::string& dataset, int size) {
    RenderSettings s;
    s.width = s.height = size;
    if (dataset == "ch2") s.mode = shared::kModeStructural;
    std::vector<uint8_t> img(static_cast<size_t>(size) * static_cast<size_t>(size) * 4);
    renderer.render(s, img.data());
}

// The CPU backend over one dataset, in the child: cells and the open-to-first-frame time.
Results cpuRuns(const std::string& dataset, const std::string& bcv, const SuiteOptions& o) {
    Results r;
    const auto t0 = Clock::now();
    const auto file = BcvFile::open(bcv);
    CpuRenderer cpu(file);
    renderFirstFrame(cpu, dataset, o.size);
    r.metrics.push_back({"open_to_first_frame_cpu_" + dataset, "CPU: .bcv open (mapping, checksums, skip cells) to the first " +
                         std::to_string(o.size) + "² frame, " + dataset, secondsSince(t0) * 1000.0, "ms", 0, ""});
    Backend b;
    b.drawCounts = true;
    b.draw = [&](const RenderSettings& s, const StereoSettings& stereo, uint8_t* image, RenderStats* stats) {
        RenderStats st;
        renderStereo(cpu, s, stereo, image, &st);
        if (stats) *stats = st;
        return st.milliseconds;
    };
    sceneCells("cpu", dataset, *file, o, b, r);
    return r;
}

// The GL backend over one dataset, in the child: a hidden window, an offscreen target.
Results glRuns(const std::string& dataset, const std::string& bcv, const SuiteOptions& o) {
    Results r;
#if !BOLDCAST_BENCH_GL
    (void)dataset;
    (void)bcv;
    (void)o;
    r.notes.push_back("gl: this build has no GL player (BOLDCAST_PLAYER=OFF)");
    return r;
#else
    if (!glfwInit()) {
        r.notes.push_back("gl: no display, so no GL context (run under xvfb-run for Mesa llvmpipe)");
        return r;
    }
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
    GLFWwindow* window = glfwCreateWindow(64, 64, "boldcast bench", nullptr, nullptr);
    if (!window) {
        glfwTerminate();
        r.notes.push_back("gl: the display offers no OpenGL 3.3 core context");
        return r;
    }
    glfwMakeContextCurrent(window);
    {
        GLuint tex = 0, fbo = 0;
        glGenTextures(1, &tex);
        glBindTexture(GL_TEXTURE_2D, tex);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, o.size, o.size, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
        glGenFramebuffers(1, &fbo);
        glBindFramebuffer(GL_FRAMEBUFFER, fbo);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex, 0);
        glBindFramebuffer(GL_FRAMEBUFFER, 0);

        const auto t0 = Clock::now();
        const auto file = BcvFile::open(bcv);
        GlRenderer gpu(file);
        renderFirstFrame(gpu, dataset, o.size);
        r.machine.glRenderer = gpu.rendererName();
        r.machine.glVersion = gpu.versionString();
        r.metrics.push_back({"open_to_first_frame_gl_" + dataset,
                             "GL: .bcv open, uploads, shader compile, first " + std::to_string(o.size) + "² frame, " + dataset,
                             secondsSince(t0) * 1000.0, "ms", 0, ""});
        // A window's frame before the swap: the draw, finished (the image is read back by
        // the counting pass).
        Backend b;
        GlStereo pair;
        b.draw = [&](const RenderSettings& s, const StereoSettings& stereo, uint8_t*, RenderStats* stats) {
            const auto f0 = Clock::now();
            RenderStats st;
            if (stereo.on()) pair.draw(gpu, s, stereo, fbo, stats ? &st : nullptr);
            else gpu.draw(s, fbo, stats ? &st : nullptr);
            glFinish();
            if (stats) {
                stats->pixelsRedrawn = st.pixelsRedrawn;
                stats->reused = st.reused;
            }
            gpu.prefetch(s.time);
            return secondsSince(f0) * 1000.0;
        };
        b.count = [&](const RenderSettings& s, const StereoSettings& stereo, uint8_t* image, RenderStats& st) {
            renderStereo(gpu, s, stereo, image, &st);
        };
        if (o.quick) b.countEvery = kQuickCountEvery;
        sceneCells("gl", dataset, *file, o, b, r);
        glDeleteFramebuffers(1, &fbo);
        glDeleteTextures(1, &tex);
    }
    glfwDestroyWindow(window);
    glfwTerminate();
    return r;
#endif
}

// VTK's fps on one of its two scenes (the peer script under xvfb-run), or < 0 when it cannot run.
// Runs a peer's command line: the "fps" of the first JSON object line it prints, or -1
// when it prints none.
double peerFps(const std::string& cmd, const std::string& what) {
    std::unique_ptr<FILE, int (*)(FILE*)> p(popen(cmd.c_str(), "r"), pclose);
    if (!p) return -1;
    std::string out;
    char buf[512];
    while (std::fgets(buf, sizeof buf, p.get())) out += buf;
    for (std::istringstream lines(out); std::getline(lines, out);)
        if (!out.empty() && out[0] == '{') return Json::parse(out, what)["fps"].asNumber();
    return -1;
}

double vtkFps(const std::string& script, const std::string& mapper, const std::string& tf, int frames, int size) {
    const std::string cmd = "xvfb-run -a -s '-screen 0 " + std::to_string(std::max(size, 640)) + "x" + std::to_string(std::max(size, 480)) +
                            "x24' /usr/bin/python3 '" + script + "' /usr/share/mricron/templates/ch2.nii.gz " + mapper + " --tf " + tf +
                            " --frames " + std::to_string(frames) + " --size " + std::to_string(size) + " 2>/dev/null";
    return peerFps(cmd, "VTK peer output");
}

// `s` as one word for bash.
std::string shellQuote(const std::string& s) {
    std::string q = "'";
    for (const char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

// A free TCP port on the loopback interface (for the peer page's web server).
int freePort() {
    const int fd = socket(AF_INET, SOCK_STREAM, 0);
    if (fd < 0) return -1;
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    int port = -1;
    if (bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0 && getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) == 0)
        port = ntohs(a.sin_port);
    close(fd);
    return port;
}

// One run of the niivue peer page (bench/peers/niivue, staged in `dir` with its
// npm packages) in headless Chromium on the X server's GL (llvmpipe under
// xvfb-run), served from `dir` for the run: its fps, or -1 with `error` set.
double niivueFps(const std::string& dir, const std::string& args, int frames, std::string& error) {
    const int port = freePort();
    if (port <= 0) {
        error = "no free loopback port";
        return -1;
    }
    std::string page = slurp(dir + "/run.mjs.in");
    const std::string from = "127.0.0.1:8765", to = "127.0.0.1:" + std::to_string(port);
    if (page.find(from) == std::string::npos) {
        error = "run.mjs does not load http://" + from;
        return -1;
    }
    for (auto at = page.find(from); at != std::string::npos; at = page.find(from, at + to.size())) page.replace(at, from.size(), to);
    AtomicFile::writeWhole(dir + "/run.mjs", page);
    const std::string p = std::to_string(port);
    const std::string cmd = "cd " + shellQuote(dir) + " && { /usr/bin/python3 -m http.server " + p + " --bind 127.0.0.1 > http.log 2>&1 & srv=$!; " +
                            "for i in $(seq 100); do /usr/bin/python3 -c \"import urllib.request; urllib.request.urlopen('http://127.0.0.1:" + p +
                            "/index.html')\" 2> /dev/null && break; sleep 0.1; done; NIIVUE_GL=llvmpipe xvfb-run -a node run.mjs " + args +
                            " --frames " + std::to_string(frames) + " 2> node.err; rc=$?; kill $srv; exit $rc; }";
    const double fps = peerFps("bash -c " + shellQuote(cmd), "niivue peer output");
    if (fps > 0) return fps;
    // Its first lines, printable (Chromium's logs carry terminal colour codes).
    std::string err;
    const std::string errFile = dir + "/node.err";
    for (const char c : (fs::exists(errFile) ? slurp(errFile) : std::string("(none: bash did not start)")).substr(0, 400))
        if (c == '\n' || c == '\t') err += ' ';
        else if (c >= 32 && c < 127) err += c;
    error = "no result; its stderr: " + err;
    return -1;
}

// niivue playing the colin27 dataset's activity over its structural, beside our
// cells of the same dataset (combined, time advancing), and niivue's static orbit.
void niivuePeers(const SuiteOptions& o, const std::string& work, Results& res, const std::function<void(const std::string&)>& say) {
    const std::string page = o.peersDir + "/niivue", pkgs = o.niivueDir;
    const bool ready = fs::exists(page + "/run.mjs") && fs::exists(page + "/index.html") && fs::exists(pkgs + "/niivue.umd.js") &&
                       fs::exists(pkgs + "/node_modules/playwright-core") && fs::exists("/usr/bin/chromium") &&
                       std::system("command -v node > /dev/null 2>&1 && command -v xvfb-run > /dev/null 2>&1") == 0;
    if (o.size != 512) {
        res.notes.push_back("--peers: niivue's peer page renders 512x512, so it runs only with --size 512");
        return;
    }
    if (!ready) {
        res.notes.push_back("--peers: niivue needs node, chromium, xvfb, " + page + " and its npm packages in " + pkgs +
                            " (bench/render_vs_niivue.sh installs them); not run");
        return;
    }
    say("peers: niivue playing the colin27 dataset's activity");
    const std::string dir = work + "/niivue", data = work + "/colin27";
    std::error_code ec;
    fs::remove_all(dir, ec);
    fs::create_directories(dir, ec);
    if (ec) throw IoError(dir, "cannot create: " + ec.message());
    fs::copy_file(page + "/index.html", dir + "/index.html");
    fs::copy_file(page + "/run.mjs", dir + "/run.mjs.in");
    fs::copy_file(pkgs + "/niivue.umd.js", dir + "/niivue.umd.js");
    fs::create_directory_symlink(fs::absolute(pkgs + "/node_modules"), dir + "/node_modules");
    fs::copy_file(data + "/struct.nii.gz", dir + "/struct.nii.gz");
    // The activity niivue shows: the same run's, as prep exports it (a second prep, so the
    // suite's prep timing stays that of the .bcv alone).
    inChild("prep of colin27 with its activity NIfTI, for niivue", work,
            [&] { prepQuietly(data + "/func.nii.gz", data + "/struct.nii.gz", dir + "/run.bcv", dir + "/activity4d.nii.gz"); });
    std::string error;
    const double playing = niivueFps(dir, "struct.nii.gz activity4d.nii.gz --animate --cal 2,6", o.frames, error);
    const double still = playing > 0 ? niivueFps(dir, "struct.nii.gz", o.frames, error) : -1;
    if (playing <= 0 || still <= 0) {
        res.notes.push_back("--peers: niivue did not run (" + error + ")");
        return;
    }
    res.metrics.push_back({"niivue_static", "niivue 0.69 orbiting colin27's structural alone (its default look), fps", still, "fps", 0, ""});
    for (const std::string& backend : o.backends) {
        const auto it = std::find_if(res.cells.begin(), res.cells.end(), [&](const Cell& c) {
            return c.dataset == "colin27" && c.backend == backend && c.scene == "combined, time advancing" && c.skip && c.ert;
        });
        if (it == res.cells.end()) continue;
        res.metrics.push_back({"vs_niivue_" + backend + "_playing", "ours (" + backend + ", skip + ERT) vs niivue 0.69, colin27 + its activity, a time step per frame, fps",
                               it->fpsMedian, "fps", playing, "niivue"});
    }
}

}  // namespace

Results runSuite(const SuiteOptions& o) {
    if (o.out.empty()) throw FormatError("--out", "", "", "is required");
    if (o.size < 16 || o.size > 4096) throw FormatError("--size", "", std::to_string(o.size), "must be 16..4096");
    if (o.frames < 1 || o.frames > 10000) throw FormatError("--frames", "", std::to_string(o.frames), "must be 1..10000");
    for (const std::string& b : o.backends)
        if (b != "cpu" && b != "gl") throw FormatError("--backends", "", b, "expected cpu and/or gl");
    const std::string work = o.out + "/work";
    std::error_code ec;
    fs::create_directories(work, ec);
    if (ec) throw IoError(work, "cannot create: " + ec.message());
    auto say = [&](const std::string& m) {
        if (o.progress) o.progress(m);
    };

    Results res;
    res.machine.cpu = cpuModel();
    res.machine.cores = static_cast<int>(std::thread::hardware_concurrency());
    res.machine.date = isoDate();
    res.machine.version = o.version;
    res.machine.suite = o.quick ? "quick" : "full";
    if (o.frames < kRecordFrames)
        res.notes.push_back("frames per cell: " + std::to_string(o.frames) + " (the record uses at least " + std::to_string(kRecordFrames) + ")");
    if (o.quick)
        res.notes.push_back("quick suite: the HCP-scale dataset is left out, and GL's samples per ray and visible bricks come from every " +
                            std::to_string(kQuickCountEvery) + "th view and the last");

    // One backend over one dataset in a child process: its results, and the child's time and peak memory.
    const auto backendChild = [&](const std::string& backend, const std::string& dataset, const std::string& bcv) {
        const std::string part = work + "/.cells-" + backend + "-" + dataset + ".json";
        const ChildRun run = inChild(backend + " renders of the " + dataset + " dataset", work, [&] {
            const Results r = backend == "cpu" ? cpuRuns(dataset, bcv, o) : glRuns(dataset, bcv, o);
            AtomicFile::writeWhole(part, toJson(r).dump());
        });
        return std::make_pair(resultsFromJson(Json::parse(slurp(part), part)), run);
    };

    std::vector<std::string> datasets = {"seed", "colin27"};
    if (!o.quick) datasets.push_back("hcp");
    for (const std::string& name : datasets) {
        const std::string dir = work + "/" + name;
        fs::create_directories(dir, ec);
        say("dataset " + name + ": simulate");
        inChild("simulating the " + name + " dataset", work, [&] {
            SimulateOptions so;
            so.seed = 1;
            if (name == "hcp") so.size = SimulateSize::Hcp;
            if (name == "seed") {
                writeSeedStructural(dir + "/struct256.nii.gz");
                so.structural = dir + "/struct256.nii.gz";
            }
            writeSimulatedRun(simulateRun(so), dir);
        });
        const std::string func = dir + "/func.nii.gz", structural = dir + "/struct.nii.gz", bcv = dir + "/run.bcv";

        say("dataset " + name + ": NIfTI read and prep");
        const double mb = static_cast<double>(fs::file_size(func)) / (1024.0 * 1024.0);
        double decompressedMB = 0;
        const ChildRun read = inChild("reading " + func, work, [&] {
            const NiftiImage img = readNifti(func);
            AtomicFile::writeWhole(work + "/.bytes", std::to_string(img.byteCount()));
        });
        decompressedMB = std::stod(slurp(work + "/.bytes")) / (1024.0 * 1024.0);
        const double gz = gunzipSeconds(func);
        res.metrics.push_back({"nifti_read_" + name, "readNifti of " + name + " func.nii.gz (" + std::to_string(int(std::lround(mb))) +
                               " MB gzipped), decompressed MB/s", decompressedMB / read.seconds, "MB/s", decompressedMB / gz,
                               "gzip -dc of the same file"});
        const ChildRun prep = inChild("prep of the " + name + " dataset", work, [&] { prepQuietly(func, structural, bcv); });
        const double zcat = gz + gunzipSeconds(structural);
        res.metrics.push_back({"prep_time_" + name, "boldcast prep of " + name + " (struct + func) to .bcv", prep.seconds, "s", zcat,
                               "gzip -dc of its two inputs"});
        res.metrics.push_back({"prep_peak_memory_" + name, "boldcast prep of " + name + ", peak resident memory", prep.peakMB, "MB", 0, ""});

        for (const std::string& backend : o.backends) {
            say("dataset " + name + ": " + backend + " renders");
            const auto [r, run] = backendChild(backend, name, bcv);
            res.cells.insert(res.cells.end(), r.cells.begin(), r.cells.end());
            res.metrics.insert(res.metrics.end(), r.metrics.begin(), r.metrics.end());
            for (const std::string& n : r.notes)
                if (std::find(res.notes.begin(), res.notes.end(), n) == res.notes.end()) res.notes.push_back(n);
            if (!r.machine.glRenderer.empty()) {
                res.machine.glRenderer = r.machine.glRenderer;
                res.machine.glVersion = r.machine.glVersion;
            }
            if (!r.cells.empty())
                res.metrics.push_back({"peak_memory_" + backend + "_" + name, backend + " renderer over " + name + ", peak resident memory",
                                       run.peakMB, "MB", 0, ""});
        }
    }

    // GL counts no unavoidable samples; the ideal is the scene's, not the backend's: the CPU's.
    for (Metric& m : res.metrics) {
        const std::string gl = "reuse_speedup_gl_";
        if (m.name.rfind(gl, 0) != 0 || m.reference > 0) continue;
        const std::string cpu = "reuse_speedup_cpu_" + m.name.substr(gl.size());
        for (const Metric& c : res.metrics)
            if (c.name == cpu && c.reference > 0) {
                m.reference = c.reference;
                m.referenceWhat = "the ideal, the CPU's count: the samples no reuse rule can avoid";
            }
    }

    if (o.peers) {
        niivuePeers(o, work, res, say);
        const std::string script = o.peersDir + "/vtk_volume_fps.py";
        const bool vtk = fs::exists(script) && std::system("/usr/bin/python3 -c 'import vtk' > /dev/null 2>&1") == 0 &&
                         std::system("command -v xvfb-run > /dev/null 2>&1") == 0;
        if (!vtk) {
            res.notes.push_back("--peers: VTK's peer needs " + script + ", python3-vtk9 and xvfb; not run");
        } else {
            say("peers: ch2 alone, ours and VTK's");
            float hi = 0;
            std::string ch2;
            inChild("packing ch2 for the peer scenes", work, [&] { writeCh2Bcv(work, hi); });
            ch2 = work + "/ch2.bcv";
            std::vector<Cell> ours;
            for (const std::string& backend : o.backends) {
                const Results r = backendChild(backend, "ch2", ch2).first;
                res.cells.insert(res.cells.end(), r.cells.begin(), r.cells.end());
                ours.insert(ours.end(), r.cells.begin(), r.cells.end());
            }
            for (const auto& [mapper, backend] : {std::pair<std::string, std::string>{"cpu", "cpu"}, {"gpu", "gl"}})
                for (const auto& [tf, scene] : {std::pair<std::string, std::string>{"translucent", "VTK peer's translucent ramp"},
                                                {"opaque", "VTK peer's opaque bump"}}) {
                    const auto it = std::find_if(ours.begin(), ours.end(), [&](const Cell& c) {
                        return c.backend == backend && c.scene == scene && c.skip && c.ert;
                    });
                    if (it == ours.end()) continue;
                    const double fps = vtkFps(script, mapper, tf, o.frames, o.size);
                    if (fps <= 0) {
                        res.notes.push_back("--peers: VTK's " + mapper + " caster did not run (" + tf + ")");
                        continue;
                    }
                    res.metrics.push_back({"vs_vtk_" + mapper + "_" + tf, "ours (" + backend + ", skip + ERT) vs VTK's " + mapper +
                                           " ray caster, ch2 " + tf + ", fps", it->fpsMedian, "fps", fps, "VTK " + mapper});
                }
        }
    }
    return res;
}

}  // namespace boldcast::bench
