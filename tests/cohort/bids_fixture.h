// Small BIDS trees for the cohort tests: tiny NIfTI runs (prep takes a fraction of a
// second over them) laid out as raw BIDS or as fMRIPrep's derivatives.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "boldcast/nifti.h"

namespace boldcast::test {

inline void writeText(const std::string& path, const std::string& text) {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    std::ofstream(path, std::ios::binary) << text;
}

inline std::string readText(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
}

// A 16x16x8 run of `volumes` int16 volumes (3 mm voxels, TR in pixdim[4]): an ellipsoidal
// brain of intensity ~1000 with noise, and a ball that follows 20 s on / 20 s off blocks.
inline void writeTinyBold(const std::string& path, int volumes = 40, double tr = 2.0, uint32_t seed = 1) {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    const int nx = 16, ny = 16, nz = 8;
    NiftiHeader h = makeHeader({nx, ny, nz, volumes}, DataType::Int16);
    Mat4 a = identity4();
    a[0][0] = a[1][1] = a[2][2] = 3.0;
    a[0][3] = -24;
    a[1][3] = -24;
    a[2][3] = -12;
    setAffine(h, a, 1, 1);
    h.pixdim[4] = tr;
    h.xyztUnits = 2 | 8;
    std::vector<int16_t> v(static_cast<size_t>(nx) * ny * nz * volumes);
    uint32_t state = seed * 2654435761u + 12345u;
    auto noise = [&]() {
        state = state * 1664525u + 1013904223u;
        return static_cast<double>(state >> 8) / static_cast<double>(1u << 24) - 0.5;
    };
    for (int t = 0; t < volumes; ++t) {
        const bool on = static_cast<int>(t * tr / 20.0) % 2 == 1;
        for (int z = 0; z < nz; ++z)
            for (int y = 0; y < ny; ++y)
                for (int x = 0; x < nx; ++x) {
                    const double dx = (x - 7.5) / 7.0, dy = (y - 7.5) / 7.0, dz = (z - 3.5) / 3.8;
                    double s = 0;
                    if (dx * dx + dy * dy + dz * dz < 1.0) {
                        s = 1000 + 10 * noise();
                        const double bx = x - 5, by = y - 9, bz = z - 4;
                        if (on && bx * bx + by * by + bz * bz < 5) s += 40;
                    }
                    v[((static_cast<size_t>(t) * nz + z) * ny + y) * nx + x] = static_cast<int16_t>(std::lround(s));
                }
    }
    std::vector<uint8_t> bytes(v.size() * 2);
    std::memcpy(bytes.data(), v.data(), bytes.size());
    writeNifti(path, NiftiImage(h, bytes));
}

// A 24x24x12 structural over the same box (2 mm voxels), uint8.
inline void writeTinyT1w(const std::string& path) {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    const int nx = 24, ny = 24, nz = 12;
    NiftiHeader h = makeHeader({nx, ny, nz}, DataType::UInt8);
    Mat4 a = identity4();
    a[0][0] = a[1][1] = a[2][2] = 2.0;
    a[0][3] = -24;
    a[1][3] = -24;
    a[2][3] = -12;
    setAffine(h, a, 1, 1);
    h.xyztUnits = 2;
    std::vector<uint8_t> v(static_cast<size_t>(nx) * ny * nz);
    for (int z = 0; z < nz; ++z)
        for (int y = 0; y < ny; ++y)
            for (int x = 0; x < nx; ++x) {
                const double dx = (x - 11.5) / 11.0, dy = (y - 11.5) / 11.0, dz = (z - 5.5) / 5.8;
                v[(static_cast<size_t>(z) * ny + y) * nx + x] = dx * dx + dy * dy + dz * dz < 1.0 ? 120 : 5;
            }
    writeNifti(path, NiftiImage(h, v));
}

// A mask on the tiny bold's grid: its ellipsoid.
inline void writeTinyMask(const std::string& path) {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    NiftiHeader h = makeHeader({16, 16, 8}, DataType::UInt8);
    Mat4 a = identity4();
    a[0][0] = a[1][1] = a[2][2] = 3.0;
    a[0][3] = -24;
    a[1][3] = -24;
    a[2][3] = -12;
    setAffine(h, a, 1, 1);
    std::vector<uint8_t> v(16 * 16 * 8);
    for (int z = 0; z < 8; ++z)
        for (int y = 0; y < 16; ++y)
            for (int x = 0; x < 16; ++x) {
                const double dx = (x - 7.5) / 7.0, dy = (y - 7.5) / 7.0, dz = (z - 3.5) / 3.8;
                v[(static_cast<size_t>(z) * 16 + y) * 16 + x] = dx * dx + dy * dy + dz * dz < 1.0 ? 1 : 0;
            }
    writeNifti(path, NiftiImage(h, v));
}

inline const char* kTinyEvents = "onset\tduration\ttrial_type\n20\t20\ttask\n60\t20\ttask\n";

// ROOT/dataset_description.json, task-motor_bold.json (TR 2), task-motor_events.tsv, and per
// subject sub-XX/anat/sub-XX_T1w.nii.gz + sub-XX/func/sub-XX_task-motor_bold.nii.gz.
inline void writeTinyDataset(const std::string& root, const std::vector<std::string>& subjects) {
    writeText(root + "/dataset_description.json", R"({"Name": "tiny", "BIDSVersion": "1.9.0"})");
    writeText(root + "/task-motor_bold.json", R"({"RepetitionTime": 2.0, "TaskName": "motor"})");
    writeText(root + "/task-motor_events.tsv", kTinyEvents);
    uint32_t seed = 1;
    for (const std::string& s : subjects) {
        writeTinyT1w(root + "/sub-" + s + "/anat/sub-" + s + "_T1w.nii.gz");
        writeTinyBold(root + "/sub-" + s + "/func/sub-" + s + "_task-motor_bold.nii.gz", 40, 2.0, seed++);
    }
}

}  // namespace boldcast::test
