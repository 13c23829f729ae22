// boldcast info FILE [--json] [--stats]
#include <cstdio>
#include <iostream>
#include <memory>

#include "boldcast/nifti.h"
#include "boldcast/nifti_summary.h"
#include "commands.h"

namespace boldcast::cmd {

namespace {
struct InfoOptions {
    std::string file;
    bool json = false;
    bool stats = false;
};
}  // namespace

Action addInfo(CLI::App& app) {
    auto o = std::make_shared<InfoOptions>();
    CLI::App* sub = app.add_subcommand("info", "Describe a NIfTI image (.nii, .nii.gz, .hdr/.img pairs, Analyze 7.5)");
    sub->add_option("file", o->file, "Image to describe")->required();
    sub->add_flag("--json", o->json, "Print one JSON object instead of text");
    sub->add_flag("--stats", o->stats, "Add min, max, mean, non-zero and NaN counts over the scaled voxel values");
    return [o]() {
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
