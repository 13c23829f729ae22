// Image output through OpenImageIO, under AtomicFile's temporary name.
#include "boldcast/image_io.h"

#include <OpenImageIO/imageio.h>

#include <filesystem>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"

namespace boldcast {

void writeImage(const std::string& path, const std::vector<uint8_t>& rgba, const std::vector<float>& rgbaFloat, int w,
                int h) {
    if (std::filesystem::path(path).extension() == ".rgba") {
        // The renderer's bytes as they are: premultiplied, row 0 at the top, no header.
        if (!rgbaFloat.empty()) throw IoError(path, ".rgba holds 8-bit pixels; write float images as .exr or .tif");
        AtomicFile::writeWhole(path, std::string(rgba.begin(), rgba.end()));
        return;
    }
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw IoError(path, "no image writer for this file type (" + OIIO::geterror() + ")");
    // The temporary keeps the extension: OpenImageIO picks the format by it.
    AtomicFile file(path, std::filesystem::path(path).extension().string());
    const bool asFloat = !rgbaFloat.empty();
    OIIO::ImageSpec spec(w, h, 4, asFloat ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
    if (!out->open(file.handOver(), spec)) throw IoError(path, "cannot write: " + out->geterror());
    const bool ok = asFloat ? out->write_image(OIIO::TypeDesc::FLOAT, rgbaFloat.data())
                            : out->write_image(OIIO::TypeDesc::UINT8, rgba.data());
    const bool closed = out->close();
    if (!ok || !closed) throw IoError(path, "cannot write: " + out->geterror());
    file.commit();
}

}  // namespace boldcast
