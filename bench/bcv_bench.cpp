// bench_bcv: how big a seed-size .bcv is and how fast it opens and plays.
//
//   bench_bcv DIR [REPEATS]
//
// Builds a seed-size dataset in memory (structural 256x256x128 float -> uint16;
// functional 64x64x24 x 126 steps on an oblique grid), with two kinds of
// activity: "sparse" (what prep displays: blobs that rise and fall with a block
// design, zero elsewhere) and "dense" (every voxel noisy: the worst case for
// compression). Writes each with codecs none, lz4 and zstd into DIR, then
// measures: file size, write time, BcvFile::open time (median of REPEATS opens,
// each a fresh mmap), first structural touch (checksum of 16 MB), and the
// per-step cost of reading activity (checksum + decode) over all steps.
// Prints a markdown table and one JSON line per file.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/error.h"

using namespace boldcast;
using Clock = std::chrono::steady_clock;

namespace {

double ms(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

FloatVolume structural() {
    Grid g;
    g.dims = {256, 256, 128};
    g.indexToWorld = {{{0.9, 0, 0, -115}, {0, 0.9, 0, -130}, {0, 0, 1.4, -80}, {0, 0, 0, 1}}};
    FloatVolume v(g);
    for (int64_t k = 0; k < 128; ++k)
        for (int64_t j = 0; j < 256; ++j)
            for (int64_t i = 0; i < 256; ++i) {
                const double x = static_cast<double>(i - 128) / 100.0, y = static_cast<double>(j - 128) / 115.0,
                             z = static_cast<double>(k - 64) / 60.0;
                const double r = std::sqrt(x * x + y * y + z * z);
                double val = 0;
                if (r < 1.0) val = r > 0.92 ? 900 : 400 + 250 * std::cos(9 * x) * std::cos(7 * y) * std::cos(5 * z);
                v.at(i, j, k) = static_cast<float>(val);
            }
    return v;
}

Grid functionalGrid() {
    Grid g;
    g.dims = {64, 64, 24};
    const double c = std::cos(0.2), s = std::sin(0.2);
    g.indexToWorld = {{{3.5 * c, -3.5 * s, 0, -100}, {3.5 * s, 3.5 * c, 0, -130}, {0, 0, 4.5, -55}, {0, 0, 0, 1}}};
    return g;
}

void activityStep(int64_t t, bool dense, std::mt19937& rng, std::vector<float>& a) {
    std::normal_distribution<float> noise(0.0f, 1.0f);
    const bool task = (t / 10) % 2 == 1;
    for (int64_t k = 0; k < 24; ++k)
        for (int64_t j = 0; j < 64; ++j)
            for (int64_t i = 0; i < 64; ++i) {
                const size_t n = static_cast<size_t>(i + 64 * (j + 64 * k));
                const double x = static_cast<double>(i), y = static_cast<double>(j), z = static_cast<double>(k);
                const double d1 = std::hypot(std::hypot(x - 20.0, y - 30.0), (z - 12.0) * 1.3);
                const double d2 = std::hypot(std::hypot(x - 44.0, y - 36.0), (z - 10.0) * 1.3);
                float v = 0;
                if (task) v = static_cast<float>(6.0 * std::exp(-d1 * d1 / 18.0) - 4.0 * std::exp(-d2 * d2 / 12.0));
                if (dense) v += noise(rng);
                else if (std::fabs(v) < 2.3f) v = 0;  // displayed activity: below threshold is zero
                a[n] = v;
            }
}

}  // namespace

int main(int argc, char** argv) {
    try {
        if (argc < 2) {
            std::fprintf(stderr, "usage: bench_bcv DIR [REPEATS]\n");
            return 2;
        }
        const std::string dir = argv[1];
        const int repeats = argc > 2 ? std::max(1, std::atoi(argv[2])) : 20;
        std::filesystem::create_directories(dir);
        const FloatVolume s = structural();
        const Grid fg = functionalGrid();
        const int64_t steps = 126;
        std::printf("| activity | codec | file MB | activity stored MB (raw MB) | write s | open ms | structural first touch ms | step read ms (median) |\n");
        std::printf("|---|---|---|---|---|---|---|---|\n");
        for (const bool dense : {false, true})
            for (const bcv::Codec codec : {bcv::Codec::None, bcv::Codec::Lz4, bcv::Codec::Zstd}) {
                const std::string path = dir + "/seed_" + (dense ? "dense_" : "sparse_") + bcvCodecName(codec) + ".bcv";
                BcvWriteOptions o;
                o.codec = codec;
                const auto t0 = Clock::now();
                {
                    BcvWriter w(path, o);
                    w.setStructural(s);
                    w.beginActivity(fg, steps, 3.0);
                    std::mt19937 rng(1234);
                    std::vector<float> a(fg.voxelCount());
                    for (int64_t t = 0; t < steps; ++t) {
                        activityStep(t, dense, rng, a);
                        w.addStep(a.data(), 3.0 * static_cast<double>(t));
                    }
                    w.finish(Json::object());
                }
                const double writeS = ms(t0) / 1000.0;
                std::vector<double> opens;
                for (int r = 0; r < repeats; ++r) {
                    const auto t1 = Clock::now();
                    const auto f = BcvFile::open(path);
                    opens.push_back(ms(t1));
                }
                const auto f = BcvFile::open(path);
                const auto t2 = Clock::now();
                volatile uint8_t sink = f->structuralVoxels()[0];
                (void)sink;
                const double touch = ms(t2);
                std::vector<double> stepMs;
                std::vector<uint8_t> scratch;
                for (int64_t t = 0; t < steps; ++t) {
                    const auto t3 = Clock::now();
                    f->stepInfo(t);
                    const uint8_t* q = f->stepVolume(t, scratch);
                    sink = q[0];
                    stepMs.push_back(ms(t3));
                }
                const Json& a = f->metadata()["activity"];
                const double mb = 1.0 / (1024.0 * 1024.0);
                std::printf("| %s | %s | %.2f | %.2f (%.2f) | %.2f | %.3f | %.2f | %.3f |\n", dense ? "dense" : "sparse",
                            bcvCodecName(codec), static_cast<double>(f->fileSize()) * mb,
                            a["stored_bytes"].asNumber() * mb, a["raw_bytes"].asNumber() * mb, writeS, median(opens), touch,
                            median(stepMs));
            }
        return 0;
    } catch (const boldcast::Error& e) {
        std::fprintf(stderr, "bench_bcv: error: %s\n", e.what());
        return 1;
    }
}
