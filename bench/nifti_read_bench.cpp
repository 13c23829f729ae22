// bench_nifti_read: how fast a NIfTI file becomes float32 voxels in memory.
//
//   bench_nifti_read make_4d OUT_BASE [NX NY NZ NT]
//       Writes a synthetic int16 fMRI-like run (default 96x96x48x120, about
//       106 MB of voxels; scl_slope 1, TR 2 s) as OUT_BASE.nii and
//       OUT_BASE.nii.gz with writeNifti. The content is a smooth "head" with
//       a slow oscillating blob, a drift and Gaussian-ish noise, so gzip sees
//       realistic (not trivially compressible) data. Deterministic.
//
//   bench_nifti_read read FILE [N] [--warmup W]
//       Times N repetitions (default 5, after W untimed ones, default 1) of
//       readNifti(FILE) + toFloat32() -- the equivalent of nibabel's
//       get_fdata(dtype=np.float32) -- and prints one JSON object with every
//       time, the median and the minimum in milliseconds, and the medians of
//       the two parts (readNifti alone, toFloat32 alone).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

#include <glm/gtc/constants.hpp>

#include "boldcast/error.h"
#include "boldcast/nifti.h"

namespace {

using Clock = std::chrono::steady_clock;
constexpr double kPi = glm::pi<double>();

double msSince(Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

std::string jsonString(const std::string& s) {
    std::string out = "\"";
    for (char c : s) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += c;
        } else if (static_cast<unsigned char>(c) < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", static_cast<unsigned>(static_cast<unsigned char>(c)));
            out += buf;
        } else {
            out += c;
        }
    }
    return out + "\"";
}

// xorshift64*: fast, deterministic, good enough for noise.
struct Rng {
    uint64_t s;
    explicit Rng(uint64_t seed) : s(seed ? seed : 0x9E3779B97F4A7C15ull) {}
    uint64_t next() {
        s ^= s >> 12;
        s ^= s << 25;
        s ^= s >> 27;
        return s * 0x2545F4914F6CDD1Dull;
    }
    // Approximately standard normal: sum of four uniforms (Irwin-Hall), rescaled.
    double gauss() {
        double sum = 0.0;
        for (int i = 0; i < 4; ++i) sum += static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0);
        return (sum - 2.0) * std::sqrt(3.0);
    }
};

int makeFourD(const std::string& base, int64_t nx, int64_t ny, int64_t nz, int64_t nt) {
    using namespace boldcast;
    const auto t0 = Clock::now();
    NiftiHeader h = makeHeader({nx, ny, nz, nt}, DataType::Int16);
    h.pixdim[1] = 2.5;
    h.pixdim[2] = 2.5;
    h.pixdim[3] = 3.0;
    h.pixdim[4] = 2.0;           // TR
    h.xyztUnits = 2 | 8;         // mm, s
    h.sclSlope = 1.0;
    h.sclInter = 0.0;
    h.description = "boldcast synthetic 4D benchmark run";
    Mat4 a = identity4();
    a[0][0] = -2.5;  // LAS-like storage, as scanners often write
    a[1][1] = 2.5;
    a[2][2] = 3.0;
    a[0][3] = 2.5 * static_cast<double>(nx) / 2.0;
    a[1][3] = -2.5 * static_cast<double>(ny) / 2.0;
    a[2][3] = -3.0 * static_cast<double>(nz) / 2.0;
    setAffine(h, a, 1, 1);

    // A static anatomy-like volume: ellipsoid head, smooth texture inside.
    const size_t vol = static_cast<size_t>(nx * ny * nz);
    const double dx = static_cast<double>(nx), dy = static_cast<double>(ny), dz = static_cast<double>(nz);
    std::vector<float> anatomy(vol), blob(vol);
    for (int64_t z = 0; z < nz; ++z)
        for (int64_t y = 0; y < ny; ++y)
            for (int64_t x = 0; x < nx; ++x) {
                const double fx = static_cast<double>(x), fy = static_cast<double>(y),
                             fz = static_cast<double>(z);
                const double u = (fx - dx / 2.0) / (0.42 * dx);
                const double v = (fy - dy / 2.0) / (0.46 * dy);
                const double w = (fz - dz / 2.0) / (0.45 * dz);
                const double r2 = u * u + v * v + w * w;
                const size_t i = static_cast<size_t>((z * ny + y) * nx + x);
                double val = 40.0;
                if (r2 < 1.0) {
                    val = 700.0 + 250.0 * std::cos(fx / 6.0) * std::sin(fy / 7.0) + 150.0 * std::cos(fz / 5.0);
                    val *= 1.0 - 0.3 * r2;
                }
                anatomy[i] = static_cast<float>(val);
                const double bu = u - 0.3, bv = v + 0.2, bw = w - 0.1;
                blob[i] = static_cast<float>(std::exp(-(bu * bu + bv * bv + bw * bw) / 0.02));
            }

    std::vector<uint8_t> bytes(vol * static_cast<size_t>(nt) * sizeof(int16_t));
    Rng rng(20240611);
    for (int64_t t = 0; t < nt; ++t) {
        const double signal = 0.03 * std::sin(2.0 * kPi * static_cast<double>(t) / 20.0);
        const double drift = 1.0 + 0.0005 * static_cast<double>(t);
        int16_t* out = reinterpret_cast<int16_t*>(bytes.data()) + static_cast<size_t>(t) * vol;
        for (size_t i = 0; i < vol; ++i) {
            double val = anatomy[i] * drift * (1.0 + signal * blob[i]) + 12.0 * rng.gauss();
            val = std::max(-32768.0, std::min(32767.0, std::round(val)));
            out[i] = static_cast<int16_t>(val);
        }
    }

    NiftiImage img(h, std::move(bytes));
    const double genMs = msSince(t0);
    const auto t1 = Clock::now();
    writeNifti(base + ".nii", img);
    const double niiMs = msSince(t1);
    const auto t2 = Clock::now();
    writeNifti(base + ".nii.gz", img);
    const double gzMs = msSince(t2);
    std::cout << "{\"nii\": " << jsonString(base + ".nii") << ", \"nii_gz\": " << jsonString(base + ".nii.gz")
              << ", \"dims\": [" << nx << ", " << ny << ", " << nz << ", " << nt << "]"
              << ", \"data_mb\": " << static_cast<double>(img.header.dataBytes()) / 1e6
              << ", \"generate_ms\": " << genMs << ", \"write_nii_ms\": " << niiMs
              << ", \"write_nii_gz_ms\": " << gzMs << "}\n";
    return 0;
}

double medianOf(std::vector<double> v) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    const size_t n = v.size();
    return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int readBench(const std::string& path, int reps, int warmup) {
    using namespace boldcast;
    std::vector<double> times, readTimes, convertTimes;
    double checksum = 0.0;
    uint64_t voxels = 0, dataBytes = 0;
    int64_t voxOffset = 0;
    bool mapped = false;
    std::string datatype;
    for (int r = 0; r < warmup + reps; ++r) {
        const auto t0 = Clock::now();
        NiftiImage img = readNifti(path);
        const double readMs = msSince(t0);
        const auto f = img.toFloat32();
        const double ms = msSince(t0);
        // Touch the result so nothing can be elided.
        double sum = 0.0;
        const size_t step = std::max<size_t>(1, f.size() / 4096);
        for (size_t i = 0; i < f.size(); i += step) sum += f[i];
        checksum = sum;
        voxels = img.voxelCount();
        dataBytes = img.header.dataBytes();
        voxOffset = img.header.voxOffset;
        mapped = img.isMapped();
        datatype = dataTypeName(img.header.datatype);
        if (r >= warmup) {
            times.push_back(ms);
            readTimes.push_back(readMs);
            convertTimes.push_back(ms - readMs);
        }
    }
    std::vector<double> sorted = times;
    std::sort(sorted.begin(), sorted.end());
    const double median = medianOf(times);
    std::cout.precision(10);
    std::cout << "{\"file\": " << jsonString(path) << ", \"reader\": \"boldcast\", \"what\": \"readNifti+toFloat32\""
              << ", \"datatype\": " << jsonString(datatype) << ", \"voxels\": " << voxels
              << ", \"decompressed_mb\": " << static_cast<double>(dataBytes + static_cast<uint64_t>(voxOffset)) / 1e6
              << ", \"mapped\": " << (mapped ? "true" : "false") << ", \"reps\": " << reps
              << ", \"times_ms\": [";
    for (size_t i = 0; i < times.size(); ++i) std::cout << (i ? ", " : "") << times[i];
    std::cout << "], \"median_ms\": " << median << ", \"min_ms\": " << (sorted.empty() ? 0.0 : sorted.front())
              << ", \"read_median_ms\": " << medianOf(readTimes)
              << ", \"convert_median_ms\": " << medianOf(convertTimes) << ", \"checksum\": " << checksum << "}\n";
    return 0;
}

int usage() {
    std::cerr << "usage:\n"
                 "  bench_nifti_read make_4d OUT_BASE [NX NY NZ NT]   (writes OUT_BASE.nii and OUT_BASE.nii.gz)\n"
                 "  bench_nifti_read read FILE [N] [--warmup W]       (times N x readNifti + toFloat32)\n";
    return 2;
}

bool parseInt(const char* s, long long& out) {
    char* end = nullptr;
    out = std::strtoll(s, &end, 10);
    return end && *end == '\0' && end != s;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        if (argc < 3) return usage();
        const std::string mode = argv[1];
        if (mode == "make_4d") {
            long long d[4] = {96, 96, 48, 120};
            if (argc != 3 && argc != 7) return usage();
            if (argc == 7)
                for (int i = 0; i < 4; ++i)
                    if (!parseInt(argv[3 + i], d[i]) || d[i] < 1) return usage();
            return makeFourD(argv[2], d[0], d[1], d[2], d[3]);
        }
        if (mode == "read") {
            long long reps = 5, warmup = 1;
            int pos = 0;
            for (int i = 3; i < argc; ++i) {
                if (std::strcmp(argv[i], "--warmup") == 0 && i + 1 < argc) {
                    if (!parseInt(argv[++i], warmup) || warmup < 0) return usage();
                } else if (pos++ == 0 && parseInt(argv[i], reps) && reps >= 1) {
                } else {
                    return usage();
                }
            }
            return readBench(argv[2], static_cast<int>(reps), static_cast<int>(warmup));
        }
        return usage();
    } catch (const boldcast::Error& e) {
        std::cerr << "bench_nifti_read: " << e.what() << "\n";
        return 1;
    }
}
