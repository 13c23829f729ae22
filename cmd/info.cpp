// boldcast info FILE [--json] [--stats]: NIfTI images, .bcv packed files and .vdb files.
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <memory>

#include "boldcast/annotation.h"
#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "boldcast/nifti_summary.h"
#include "boldcast/vdb_io.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {

struct InfoOptions {
    std::string file;
    bool json = false;
    bool stats = false;
};

enum class Kind { Nifti, Bcv, Vdb };

// By content, not by name: the first bytes of a .bcv and a .vdb are magic numbers.
Kind sniff(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    unsigned char b[8] = {0};
    in.read(reinterpret_cast<char*>(b), 8);
    if (in.gcount() == 8 && std::memcmp(b, bcv::kMagic, 8) == 0) return Kind::Bcv;
    // OpenVDB files start with the int32 0x56444220 ("VDB "), little-endian.
    if (in.gcount() >= 4 && b[0] == 0x20 && b[1] == 0x42 && b[2] == 0x44 && b[3] == 0x56) return Kind::Vdb;
    return Kind::Nifti;
}

std::string bcvText(const BcvFile& f) {
    const Json j = bcvInfoJson(f);
    std::string s = f.path() + "\n  format        bcv " + j["version"].asString() + ", " + toString(f.fileSize()) + " bytes, " +
                    toString(f.sections().size()) + " sections\n";
    auto dims = [](const Grid& g) {
        return toString(g.dims[0]) + " x " + toString(g.dims[1]) + " x " + toString(g.dims[2]);
    };
    if (f.hasStructural())
        s += "  structural    " + dims(f.structuralGrid()) + " " + j["structural"]["dtype"].asString() + ", bricks of " +
             toString(f.bricks().brickSize) + " (" + toString(f.bricks().count()) + ")\n";
    if (f.timesteps() > 0) {
        const Json& a = j["activity"];
        s += "  functional    " + dims(f.functionalGrid()) + " x " + toString(f.timesteps()) + " steps, TR " +
             toString(f.trSeconds()) + " s\n";
        s += "  activity      " + a["dtype"].asString() + ", " + a["codec"].asString();
        if (!a["mode"].isNull()) s += ", mode " + a["mode"].dump();
        if (!a["units"].isNull()) s += ", units " + a["units"].dump();
        if (!a["default_threshold"].isNull()) s += ", default threshold " + a["default_threshold"].dump();
        s += "\n";
        // Which test made the map (prep's activity.inference), as the players' colour bar legend reads it.
        if (const std::string legend = inferenceLegend(fileInference(f)); !legend.empty()) s += "  inference     " + legend + "\n";
    }
    return s;
}

}  // namespace

Action addInfo(CLI::App& app) {
    auto o = std::make_shared<InfoOptions>();
    CLI::App* sub = app.add_subcommand("info", "Describe a NIfTI image (.nii, .nii.gz, .hdr/.img, Analyze 7.5), a .bcv or a .vdb file");
    sub->add_option("file", o->file, "File to describe")->required();
    sub->add_flag("--json", o->json, "Print one JSON object instead of text");
    sub->add_flag("--stats", o->stats, "NIfTI: add min, max, mean, non-zero and NaN counts over the scaled voxel values");
    return [o]() {
        const Kind kind = sniff(o->file);
        if (kind != Kind::Nifti && o->stats)
            throw Error(o->file + ": --stats applies to NIfTI images only");
        if (kind == Kind::Bcv) {
            const auto f = BcvFile::open(o->file);
            if (o->json) std::cout << bcvInfoJson(*f).dump(2) << "\n";
            else std::cout << bcvText(*f);
            return 0;
        }
        if (kind == Kind::Vdb) {
            const Json j = vdbInfoJson(o->file);
            if (o->json) {
                std::cout << j.dump(2) << "\n";
                return 0;
            }
            std::cout << o->file << "\n  format        OpenVDB (file version " << j["file_version"].dump() << ", library "
                      << j["library_version"].asString() << "), " << j["grids"].size() << " grids\n";
            for (const Json& g : j["grids"].items()) {
                std::cout << "  grid          " << g["name"].asString() << ": " << g["value_type"].asString() << ", "
                          << g["active_voxel_count"].dump() << " active voxels";
                if (const Json* d = g["metadata"].find("dims")) std::cout << ", dims " << d->dump();
                if (const Json* t = g["metadata"].find("time_seconds")) std::cout << ", t = " << t->dump() << " s";
                std::cout << "\n";
            }
            return 0;
        }
        // The voxels are always read, so a truncated or corrupt file is reported even without --stats.
        const NiftiImage img = readNifti(o->file);
        VoxelStats stats;
        if (o->stats) stats = computeStats(img);
        for (const auto& w : img.header.warnings) std::fprintf(stderr, "boldcast: warning: %s: %s\n", o->file.c_str(), w.c_str());
        if (o->json) std::cout << niftiInfoJson(img, o->stats ? &stats : nullptr).dump(2) << "\n";
        else std::cout << niftiInfoText(img, o->stats ? &stats : nullptr);
        return 0;
    };
}

}  // namespace boldcast::cmd
