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

namespace sim {

std::string eventsTsv(const std::vector<Event>& events) {
    std::string tsv = "onset\tduration\ttrial_type\n";
    for (const Event& e : events)
        tsv += formatSeconds(e.onset) + "\t" + formatSeconds(e.duration) + "\t" + (e.trialType.empty() ? "n/a" : e.trialType) + "\n";
    return tsv;
}

NiftiHeader functionalVolumeHeader(const SimulatedRun& run, DataType type, const std::string& description) {
    const Grid& grid = run.truth.grid;
    NiftiHeader h = makeHeader({grid.dims[0], grid.dims[1], grid.dims[2]}, type);
    const int code = run.functional.header.sformCode > 0 ? run.functional.header.sformCode : 2;
    setAffine(h, grid.indexToWorld, code, code);
    h.xyztUnits = 2;  // mm
    h.description = description;
    return h;
}

NiftiImage truthImage(const SimulatedRun& run) {
    NiftiHeader h = functionalVolumeHeader(run, DataType::Float32, "boldcast simulate truth: +1 positive, -1 negative");
    std::vector<uint8_t> bytes(run.truth.voxels.size() * sizeof(float));
    if (!bytes.empty()) std::memcpy(bytes.data(), run.truth.voxels.data(), bytes.size());
    return NiftiImage(std::move(h), std::move(bytes));
}

}  // namespace sim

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

    const std::string eventsPath = dir + "events.tsv";
    AtomicFile::writeWhole(eventsPath, sim::eventsTsv(run.events));
    paths.push_back(eventsPath);

    const std::string truthPath = dir + "truth.nii.gz";
    writeNifti(truthPath, sim::truthImage(run));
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
