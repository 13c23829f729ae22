// Writes a simulated run's five files (seven with motion).
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"
#include "boldcast/simulate.h"

namespace boldcast {

namespace {

std::string formatSeconds(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.10g", v);
    return buf;
}

}  // namespace

std::vector<std::string> writeSimulatedRun(const SimulatedRun& run, const std::string& directory) {
    namespace fs = std::filesystem;
    const std::string where = directory.empty() ? std::string(".") : directory;
    std::error_code ec;
    fs::create_directories(where, ec);
    if (ec || !fs::is_directory(where)) throw IoError(where, "cannot create the directory: " + ec.message());
    const std::string dir = where.back() == '/' ? where : where + "/";
    std::vector<std::string> paths;

    const std::string structPath = dir + "struct.nii.gz";
    writeNifti(structPath, run.structural);
    paths.push_back(structPath);

    const std::string funcPath = dir + "func.nii.gz";
    writeNifti(funcPath, run.functional);
    paths.push_back(funcPath);

    std::string tsv = "onset\tduration\ttrial_type\n";
    for (const Event& e : run.events)
        tsv += formatSeconds(e.onset) + "\t" + formatSeconds(e.duration) + "\t" + (e.trialType.empty() ? "n/a" : e.trialType) + "\n";
    const std::string eventsPath = dir + "events.tsv";
    AtomicFile::writeWhole(eventsPath, tsv);
    paths.push_back(eventsPath);

    const Grid& grid = run.truth.grid;
    NiftiHeader th = makeHeader({grid.dims[0], grid.dims[1], grid.dims[2]}, DataType::Float32);
    const int code = run.functional.header.sformCode > 0 ? run.functional.header.sformCode : 2;
    setAffine(th, grid.indexToWorld, code, code);
    th.description = "boldcast simulate truth: +1 positive, -1 negative";
    std::vector<uint8_t> truthBytes(run.truth.voxels.size() * sizeof(float));
    if (!truthBytes.empty()) std::memcpy(truthBytes.data(), run.truth.voxels.data(), truthBytes.size());
    const std::string truthPath = dir + "truth.nii.gz";
    writeNifti(truthPath, NiftiImage(std::move(th), std::move(truthBytes)));
    paths.push_back(truthPath);

    if (run.raw.byteCount() > 0) {
        const std::string rawPath = dir + "func_raw.nii.gz";
        writeNifti(rawPath, run.raw);
        paths.push_back(rawPath);
        const std::string confoundsPath = dir + "confounds.tsv";
        AtomicFile::writeWhole(confoundsPath, confoundsTsv(simulatedConfounds(run)));
        paths.push_back(confoundsPath);
    }

    const std::string jsonPath = dir + "simulation.json";
    AtomicFile::writeWhole(jsonPath, run.description.dump(2) + "\n");
    paths.push_back(jsonPath);
    return paths;
}

}  // namespace boldcast
