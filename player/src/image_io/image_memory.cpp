// PNG bytes in memory through OpenImageIO's vector writer and memory reader.
#include "boldcast/image_memory.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include "boldcast/error.h"

namespace boldcast {

std::vector<uint8_t> encodePng(const uint8_t* pixels, int width, int height, int channels, const std::string& name) {
    if (width < 1 || height < 1 || channels < 1 || channels > 4)
        throw IoError(name, "cannot encode a " + std::to_string(width) + "x" + std::to_string(height) + " image of " +
                                std::to_string(channels) + " channels as PNG");
    std::vector<unsigned char> bytes;
    OIIO::Filesystem::IOVecOutput proxy(bytes);
    auto out = OIIO::ImageOutput::create("png");
    if (!out) throw IoError(name, "OpenImageIO has no PNG writer (" + OIIO::geterror() + ")");
    if (!out->set_ioproxy(&proxy)) throw IoError(name, "OpenImageIO's PNG writer cannot write to memory");
    OIIO::ImageSpec spec(width, height, channels, OIIO::TypeDesc::UINT8);
    // Fast deflate: a report's pictures encode four times faster than at zlib's default
    // level 6, for a tenth more bytes.
    spec.attribute("png:compressionLevel", 1);
    // The name only labels OpenImageIO's messages: the proxy receives the bytes.
    if (!out->open(name, spec)) throw IoError(name, "cannot encode PNG: " + out->geterror());
    const bool ok = out->write_image(OIIO::TypeDesc::UINT8, pixels);
    const bool closed = out->close();
    if (!ok || !closed) throw IoError(name, "cannot encode PNG: " + out->geterror());
    return std::vector<uint8_t>(bytes.begin(), bytes.end());
}

DecodedImage decodePng(const std::vector<uint8_t>& bytes, const std::string& name) {
    OIIO::Filesystem::IOMemReader proxy(bytes.data(), bytes.size());
    auto in = OIIO::ImageInput::create("png");
    if (!in) throw IoError(name, "OpenImageIO has no PNG reader (" + OIIO::geterror() + ")");
    if (!in->set_ioproxy(&proxy)) throw IoError(name, "OpenImageIO's PNG reader cannot read from memory");
    OIIO::ImageSpec spec;
    if (!in->open(name, spec))
        throw FormatError(name, "", "", "not a PNG OpenImageIO can read: " + in->geterror());
    DecodedImage img;
    img.width = spec.width;
    img.height = spec.height;
    img.channels = spec.nchannels;
    img.pixels.resize(static_cast<size_t>(img.width) * static_cast<size_t>(img.height) * static_cast<size_t>(img.channels));
    if (!in->read_image(0, 0, 0, img.channels, OIIO::TypeDesc::UINT8, img.pixels.data()))
        throw FormatError(name, "", "", "cannot decode: " + in->geterror());
    in->close();
    return img;
}

}  // namespace boldcast
