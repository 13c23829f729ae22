// bench_render: CPU renderer frame rates, skip vs no-skip and ERT on/off, in one run.
//
//   bench_render OUT_DIR [COMBINED.bcv] [FRAMES] [SIZE]
//
// Scenes (SIZE² pixels, the camera orbiting 360° over FRAMES frames, as the VTK peer does):
//   translucent: Colin27 (ch2) alone with the VTK peer's ramp (opacity 0 up to 25 % of the
//                data range, rising to 0.08 at its top; grey), one-voxel steps;
//   opaque:      ch2 with the peer's scalp bump (0 → 0.8 at 55 % → 0 at 80 %);
//   combined:    a prep'd .bcv (ch2 + seed-size activity), the time step advancing every frame.
// For each: median ms per frame and fps, samples per ray, ns per sample per core, the
// fraction of zero-opacity samples that skipping removed, and whether skip/no-skip images
// are identical. Prints a markdown table.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "bench_scenes.h"
#include "boldcast/error.h"
#include "boldcast/raycast.h"

using namespace boldcast;

namespace {

struct Result {
    double ms = 0, samplesPerRay = 0, zero = 0;
    uint64_t samples = 0;
    std::vector<uint8_t> last;
};

Result run(CpuRenderer& r, RenderSettings s, int frames, bool advanceTime) {
    Result out;
    std::vector<double> ms;
    std::vector<uint8_t> img(static_cast<size_t>(s.width) * s.height * 4);
    uint64_t rays = 0;
    const double az0 = s.camera.azimuthDeg;
    for (int f = 0; f < frames; ++f) {
        s.camera.azimuthDeg = az0 + 360.0 * f / frames;
        if (advanceTime) s.time = f % std::max<int64_t>(1, r.file().timesteps());
        RenderStats st;
        r.render(s, img.data(), &st);
        ms.push_back(st.milliseconds);
        out.samples += st.samples;
        out.zero += static_cast<double>(st.zeroOpacitySamples);
        rays += st.rays;
    }
    std::sort(ms.begin(), ms.end());
    out.ms = ms[ms.size() / 2];
    out.samplesPerRay = rays ? static_cast<double>(out.samples) / static_cast<double>(rays) : 0;
    out.last = img;
    return out;
}

void row(const char* scene, CpuRenderer& r, RenderSettings s, int frames, bool advance) {
    const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
    RenderSettings noSkip = s, noErt = s;
    noSkip.skip = false;
    noErt.useErt = false;
    const Result a = run(r, s, frames, advance), b = run(r, noSkip, frames, advance), e = run(r, noErt, frames, advance);
    const double removed = b.zero > 0 ? (static_cast<double>(b.samples) - static_cast<double>(a.samples)) / b.zero : 0.0;
    std::printf("| %s | %.1f ms (%.1f fps) | %.1f ms (%.1f fps) | %.2fx | %.1f ms | %.0f / %.0f | %.1f | %.0f %% | %.0f %% | %s |\n", scene,
                a.ms, 1000.0 / a.ms, b.ms, 1000.0 / b.ms, b.ms / a.ms, e.ms, a.samplesPerRay, b.samplesPerRay,
                a.ms * 1e6 * cores / (static_cast<double>(a.samples) / frames), 100.0 * b.zero / static_cast<double>(b.samples),
                100.0 * removed, a.last == b.last ? "yes" : "NO");
}

}  // namespace

int main(int argc, char** argv) {
    try {
        if (argc < 2) {
            std::fprintf(stderr, "usage: bench_render OUT_DIR [COMBINED.bcv] [FRAMES] [SIZE]\n");
            return 2;
        }
        const std::string dir = argv[1];
        const std::string combined = argc > 2 ? argv[2] : "";
        const int frames = argc > 3 ? std::max(1, std::atoi(argv[3])) : 20;
        const int size = argc > 4 ? std::max(16, std::atoi(argv[4])) : 512;
        // ch2 alone, packed as a structural-only .bcv.
        float hi = 0;
        const std::string ch2Path = bench::writeCh2Bcv(dir, hi);
        CpuRenderer ch2r(BcvFile::open(ch2Path));
        RenderSettings s;
        s.width = s.height = size;
        s.windowLo = 0;
        s.windowHi = hi;
        std::printf("| scene | skip | no skip | speed-up | ERT off | samples/ray skip / no-skip | ns/sample/core | zero-opacity samples | of them skipped | identical |\n");
        std::printf("|---|---|---|---|---|---|---|---|---|---|\n");
        s.tf = parseTf(bench::kTranslucentTf);
        row("ch2 translucent (VTK peer's ramp)", ch2r, s, frames, false);
        s.tf = parseTf(bench::kOpaqueTf);
        row("ch2 opaque (VTK peer's bump)", ch2r, s, frames, false);
        if (!combined.empty()) {
            // First frame: from opening the file (mapping, table, metadata) to the first image done.
            const auto t0 = std::chrono::steady_clock::now();
            {
                CpuRenderer first(BcvFile::open(combined));
                RenderSettings f;
                f.width = f.height = size;
                std::vector<uint8_t> img(static_cast<size_t>(size) * size * 4);
                first.render(f, img.data());
            }
            std::printf("\nfirst frame of %s (open + checksums + render): %.0f ms\n\n", combined.c_str(),
                        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
            CpuRenderer cr(BcvFile::open(combined));
            RenderSettings c;
            c.width = c.height = size;
            row("combined: ch2 + activity, time advancing", cr, c, frames, true);
            c.mode = shared::kModeActivity;
            row("activity only, time advancing", cr, c, frames, true);
        }
        return 0;
    } catch (const Error& e) {
        std::fprintf(stderr, "bench_render: error: %s\n", e.what());
        return 1;
    }
}
