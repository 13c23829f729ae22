// bench_micro: the hot paths alone, in items per second (medians over REPS runs):
//   NIfTI decode   readNifti of Colin27 (ch2.nii.gz): decompressed bytes/s and voxels/s;
//   brick build    brickMinMax + buildOctree over Colin27's voxels: bricks/s and voxels/s;
//   ray march      CpuRenderer, Colin27 translucent (the VTK peer's ramp), 256², skipping on: samples/s.
//
//   bench_micro OUT_DIR [REPS]     (OUT_DIR gets the packed ch2.bcv)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "bench_scenes.h"
#include "boldcast/bricks.h"
#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "boldcast/raycast.h"

using namespace boldcast;

namespace {

using Clock = std::chrono::steady_clock;

// Median seconds of `reps` runs of fn, after one untimed run.
double medianSeconds(int reps, const std::function<void()>& fn) {
    fn();
    std::vector<double> s;
    for (int i = 0; i < reps; ++i) {
        const auto t0 = Clock::now();
        fn();
        s.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    }
    std::sort(s.begin(), s.end());
    return s[s.size() / 2];
}

void row(const char* path, const char* what, double items, const char* unit, double seconds) {
    std::printf("| %s | %s | %.3g %s/s | %.2f ms |\n", path, what, items / seconds, unit, seconds * 1000.0);
}

}  // namespace

int main(int argc, char** argv) {
    try {
        if (argc < 2) {
            std::fprintf(stderr, "usage: bench_micro OUT_DIR [REPS]\n");
            return 2;
        }
        const std::string dir = argv[1];
        const int reps = argc > 2 ? std::max(1, std::atoi(argv[2])) : 5;
        std::error_code ec;
        std::filesystem::create_directories(dir, ec);
        if (ec) throw IoError(dir, "cannot create: " + ec.message());
        const std::string ch2 = "/usr/share/mricron/templates/ch2.nii.gz";
        std::printf("| hot path | what | throughput | median time |\n|---|---|---:|---:|\n");

        NiftiImage img;
        const double decode = medianSeconds(reps, [&] { img = readNifti(ch2); });
        row("NIfTI decode", "readNifti(ch2.nii.gz), gzip inflate into the voxel buffer", static_cast<double>(img.byteCount()) / 1e6, "MB",
            decode);
        row("NIfTI decode", "the same, voxels", static_cast<double>(img.voxelCount()), "voxel", decode);

        const BrickGrid grid({img.header.dims[0], img.header.dims[1], img.header.dims[2]}, 16);
        if (img.header.datatype != DataType::UInt8) throw Error(ch2 + ": expected uint8 voxels");
        const double bricks = medianSeconds(reps, [&] { buildOctree(grid, brickMinMax(img.bytes(), grid)); });
        row("brick build", "brickMinMax + buildOctree, 16³ bricks with apron", static_cast<double>(grid.count()), "brick", bricks);
        row("brick build", "the same, voxels", static_cast<double>(img.voxelCount()), "voxel", bricks);

        float hi = 0;
        CpuRenderer r(BcvFile::open(bench::writeCh2Bcv(dir, hi)));
        RenderSettings s;
        s.width = s.height = 256;
        s.windowLo = 0;
        s.windowHi = hi;
        s.tf = parseTf(bench::kTranslucentTf);
        std::vector<uint8_t> rgba(256 * 256 * 4);
        RenderStats st;
        const double march = medianSeconds(reps, [&] { r.render(s, rgba.data(), &st); });
        row("ray march", "CpuRenderer, ch2 translucent, 256², skipping on (all cores)", static_cast<double>(st.samples), "sample", march);
        row("ray march", "the same, rays", static_cast<double>(st.rays), "ray", march);
        return 0;
    } catch (const Error& e) {
        std::fprintf(stderr, "bench_micro: error: %s\n", e.what());
        return 1;
    }
}
