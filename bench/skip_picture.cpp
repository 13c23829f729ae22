// bench_skip_picture: what empty-space skipping keeps, as a picture for docs/render.md.
//
//   bench_skip_picture RUN.bcv OUT_DIR
//
// For the demo's view (time step 17, the "brain" preset, activity over anatomy, the
// head cut at x = -40 mm, seen from the left), writes OUT_DIR/skip_anatomy.png (the
// render) and OUT_DIR/skip_cells.png: the same view of SkipGrid's flagged level-0
// cells (2³ voxels) as a translucent solid, structural-only cells faint orange and
// cells that may hold activity white-yellow; everything outside them is skipped.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/image_io.h"
#include "boldcast/raycast.h"
#include "boldcast/skip_grid.h"

using namespace boldcast;

namespace {

RenderSettings demoView() {
    RenderSettings s;
    s.width = s.height = 360;
    s.time = 17;
    s.camera.azimuthDeg = -90;
    s.camera.elevationDeg = 10;
    s.tf = presetTf("brain");
    s.blend = shared::kBlendActivityOverAnatomy;
    s.clips.push_back({{-1, 0, 0}, 40.0});
    return s;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        if (argc != 3) {
            std::fprintf(stderr, "usage: bench_skip_picture RUN.bcv OUT_DIR\n");
            return 2;
        }
        const std::string dir = argv[2];
        std::filesystem::create_directories(dir);
        const auto file = BcvFile::open(argv[1]);
        CpuRenderer renderer(file);
        const RenderSettings view = demoView();
        std::vector<uint8_t> rgba(static_cast<size_t>(view.width) * view.height * 4);
        renderer.render(view, rgba.data());
        writeImage(dir + "/skip_anatomy.png", rgba, {}, view.width, view.height);

        // The flags of the same settings, one value per voxel of the brick space:
        // 0 empty, 1 structural only, 2 activity possible.
        SkipGrid grid(*file);
        grid.update(renderer.resolved(view));
        const Grid& space = file->brickSpace();
        FloatVolume cells(space);
        const auto& d = grid.dims(0);
        const std::vector<uint8_t>& flags = grid.flags(0);
        const int64_t c = grid.cellSize();
        for (int64_t k = 0; k < space.dims[2]; ++k)
            for (int64_t j = 0; j < space.dims[1]; ++j)
                for (int64_t i = 0; i < space.dims[0]; ++i) {
                    const uint8_t f = flags[static_cast<size_t>(i / c + d[0] * (j / c + d[1] * (k / c)))];
                    cells.voxels[space.index(i, j, k)] = (f & kCellActivity) ? 2.0f : (f ? 1.0f : 0.0f);
                }
        const std::string cellsPath = dir + "/skip_cells.bcv";
        {
            BcvWriter w(cellsPath, {});
            w.setStructural(cells);
            w.finish(Json::object());
        }
        CpuRenderer cellRenderer(BcvFile::open(cellsPath));
        RenderSettings s = demoView();
        s.mode = shared::kModeStructural;
        s.windowLo = 0;
        s.windowHi = 2;
        // Faint orange for structural cells (value 1), denser white-yellow for activity cells (2).
        s.tf = parseTf("0:0,0.4:0,0.45:0.012,0.55:0.012,0.6:0,0.9:0,0.95:0.35,1:0.35");
        s.lut = resolveLut("hot");
        cellRenderer.render(s, rgba.data());
        writeImage(dir + "/skip_cells.png", rgba, {}, s.width, s.height);
        std::filesystem::remove(cellsPath);
        std::printf("wrote %s/skip_anatomy.png and %s/skip_cells.png\n", dir.c_str(), dir.c_str());
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_skip_picture: error: %s\n", e.what());
        return 1;
    }
}
