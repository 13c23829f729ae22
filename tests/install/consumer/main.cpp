// consumer NIFTI OUT.bcv: reads a NIfTI, packs its volume into a .bcv and reads that
// back, through the installed headers and library only. Prints what it read.
#include <cstdio>
#include <exception>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/nifti.h"
#include "boldcast/version.h"

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: consumer NIFTI OUT.bcv\n");
        return 2;
    }
    try {
        const boldcast::NiftiImage nii = boldcast::readNifti(argv[1]);
        boldcast::FloatVolume v;
        v.grid.dims = {nii.header.dims[0], nii.header.dims[1], nii.header.dims[2]};
        v.grid.indexToWorld = nii.header.bestAffine();
        v.voxels.resize(v.grid.voxelCount());
        nii.valuesToFloat(v.voxels.data(), 0, v.voxels.size());
        {
            boldcast::BcvWriter w(argv[2], {});
            w.setStructural(v);
            w.finish(boldcast::Json::object());
        }
        const auto bcv = boldcast::BcvFile::open(argv[2]);
        const boldcast::FloatVolume back = bcv->structuralVolume();
        // The .bcv quantizes to 8 or 16 bits: the largest difference is at most one step.
        double worst = 0;
        for (size_t i = 0; i < v.voxels.size(); ++i) worst = std::max<double>(worst, std::abs(back.voxels[i] - v.voxels[i]));
        const auto& d = bcv->structuralGrid().dims;
        std::printf("boldcast %s: nifti %lldx%lldx%lld, bcv %lldx%lldx%lld, steps %lld, max difference %s one quantization step\n",
                    boldcast::kVersion, static_cast<long long>(v.grid.dims[0]), static_cast<long long>(v.grid.dims[1]),
                    static_cast<long long>(v.grid.dims[2]), static_cast<long long>(d[0]), static_cast<long long>(d[1]),
                    static_cast<long long>(d[2]), static_cast<long long>(bcv->timesteps()),
                    worst <= bcv->structuralScale() * (1 + 1e-6) ? "within" : "beyond");
    } catch (const std::exception& e) {
        std::fprintf(stderr, "consumer: %s\n", e.what());
        return 1;
    }
    return 0;
}
