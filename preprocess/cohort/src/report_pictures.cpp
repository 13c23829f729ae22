// A run's pictures for its report: the annotated cut-away at the peak and the contact
// sheet over time, rendered by the CPU renderer and encoded as PNG in memory.
#include <algorithm>
#include <cmath>

#include "boldcast/annotation_image.h"
#include "boldcast/image_memory.h"
#include "boldcast/transfer.h"
#include "report_parts.h"

namespace boldcast::report {

namespace {

// Premultiplied RGBA over black is its colour channels as they are.
Picture encode(const std::vector<uint8_t>& rgba, int width, int height, const std::string& name) {
    std::vector<uint8_t> rgb(static_cast<size_t>(width) * static_cast<size_t>(height) * 3);
    for (size_t i = 0, n = rgb.size() / 3; i < n; ++i)
        for (size_t c = 0; c < 3; ++c) rgb[i * 3 + c] = rgba[i * 4 + c];
    Picture p;
    p.png = encodePng(rgb.data(), width, height, 3, name);
    p.width = width;
    p.height = height;
    return p;
}

}  // namespace

RenderSettings cutawayScene(const BcvFile& file, const RunAnalysis& run, int size) {
    RenderSettings s;
    s.width = s.height = size;
    s.camera.azimuthDeg = -90.0;
    s.camera.elevationDeg = 10.0;
    s.tf = presetTf("brain");
    s.blend = shared::kBlendActivityOverAnatomy;
    s.mode = file.hasStructural() ? shared::kModeCombined : shared::kModeActivity;
    // Seen from the left, the head is cut away up to the peak's sagittal plane: -x <= -x_peak.
    if (run.hasPeak) s.clips.push_back({{-1.0, 0.0, 0.0}, -run.peakWorld[0]});
    s.time = run.peakStep;
    return s;
}

std::vector<uint8_t> renderCutaway(CpuRenderer& renderer, const RunAnalysis& run, int size) {
    std::vector<uint8_t> rgba(static_cast<size_t>(size) * static_cast<size_t>(size) * 4);
    renderer.render(cutawayScene(renderer.file(), run, size), rgba.data());
    return rgba;
}

Picture annotatedCutaway(CpuRenderer& renderer, const RunAnalysis& run, std::vector<uint8_t> rgba, int size) {
    const RenderSettings s = renderer.resolved(cutawayScene(renderer.file(), run, size));
    drawAnnotations(annotationLayout(renderer.file(), s), rgba.data(), size, size);
    return encode(rgba, size, size, renderer.file().path() + " cut-away");
}

Picture cutawayThumbnail(CpuRenderer& renderer, const RunAnalysis& run, const std::vector<uint8_t>& rgba, int size, int shrink) {
    const int small = size / shrink;
    std::vector<uint8_t> out(static_cast<size_t>(small) * static_cast<size_t>(small) * 4);
    const size_t n = static_cast<size_t>(shrink) * static_cast<size_t>(shrink);
    for (size_t y = 0; y < static_cast<size_t>(small); ++y)
        for (size_t x = 0; x < static_cast<size_t>(small); ++x)
            for (size_t c = 0; c < 4; ++c) {
                // Premultiplied values average correctly as they are.
                size_t sum = 0;
                for (size_t dy = 0; dy < static_cast<size_t>(shrink); ++dy)
                    for (size_t dx = 0; dx < static_cast<size_t>(shrink); ++dx)
                        sum += rgba[((y * static_cast<size_t>(shrink) + dy) * static_cast<size_t>(size) + x * static_cast<size_t>(shrink) + dx) * 4 + c];
                out[(y * static_cast<size_t>(small) + x) * 4 + c] = static_cast<uint8_t>((sum + n / 2) / n);
            }
    AnnotationParts parts;
    parts.timeStamp = parts.orientation = parts.motion = false;
    const RenderSettings s = renderer.resolved(cutawayScene(renderer.file(), run, small));
    drawAnnotations(annotationLayout(renderer.file(), s, parts), out.data(), small, small);
    return encode(out, small, small, renderer.file().path() + " thumbnail");
}

RowFigures rowFigures(CpuRenderer& renderer, const RunAnalysis& run, const std::vector<uint8_t>& cutaway) {
    RowFigures f;
    f.peakValue = run.peakValue;
    f.units = run.units;
    f.censoring = run.motion.hasFdCensor;
    f.censoredSteps = static_cast<int64_t>(run.motion.censored.size());
    f.timesteps = run.timesteps;
    f.thumbnail = cutawayThumbnail(renderer, run, cutaway, kCutawaySize, kThumbnailShrink);
    return f;
}

std::vector<int64_t> sheetSteps(int64_t timesteps, int tiles) {
    const int64_t n = std::min<int64_t>(tiles, timesteps);
    std::vector<int64_t> steps;
    for (int64_t i = 0; i < n; ++i)
        steps.push_back(n == 1 ? 0 : static_cast<int64_t>(std::llround(static_cast<double>(i) * static_cast<double>(timesteps - 1) /
                                                                       static_cast<double>(n - 1))));
    return steps;
}

Picture renderContactSheet(CpuRenderer& renderer, const RunAnalysis& run, const std::vector<int64_t>& steps, int tileSize) {
    const BcvFile& file = renderer.file();
    const int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(steps.size()))));
    RenderSettings s = cutawayScene(file, run, tileSize);
    std::vector<RenderSettings> tiles;
    for (const int64_t t : steps) {
        s.time = t;
        tiles.push_back(renderer.resolved(s));
    }
    const SheetLayout sheet = contactSheetLayout(file, tiles, cols, false);
    std::vector<uint8_t> framed(static_cast<size_t>(sheet.width) * static_cast<size_t>(sheet.height) * 4, 0);
    std::vector<uint8_t> tile(static_cast<size_t>(tileSize) * static_cast<size_t>(tileSize) * 4);
    const size_t row = static_cast<size_t>(tileSize) * 4;
    for (size_t i = 0; i < steps.size(); ++i) {
        s.time = steps[i];
        // One camera for every tile: the renderer redraws only what the time step changes.
        renderer.render(s, tile.data());
        const size_t x0 = static_cast<size_t>(sheet.tilesX) + (i % static_cast<size_t>(cols)) * static_cast<size_t>(tileSize);
        const size_t y0 = static_cast<size_t>(sheet.tilesY) + (i / static_cast<size_t>(cols)) * static_cast<size_t>(tileSize);
        for (size_t y = 0; y < static_cast<size_t>(tileSize); ++y)
            std::copy(tile.begin() + static_cast<std::ptrdiff_t>(y * row), tile.begin() + static_cast<std::ptrdiff_t>((y + 1) * row),
                      framed.begin() + static_cast<std::ptrdiff_t>(((y0 + y) * static_cast<size_t>(sheet.width) + x0) * 4));
    }
    drawAnnotations(sheet.layout, framed.data(), sheet.width, sheet.height);
    return encode(framed, sheet.width, sheet.height, file.path() + " contact sheet");
}

std::string imgTag(const Picture& picture, const std::string& cssClass, const std::string& alt) {
    return "<img class=\"" + escapeHtml(cssClass) + "\" width=\"" + std::to_string(picture.width) + "\" height=\"" +
           std::to_string(picture.height) + "\" alt=\"" + escapeHtml(alt) + "\" src=\"data:image/png;base64," +
           base64(picture.png) + "\">";
}

}  // namespace boldcast::report
