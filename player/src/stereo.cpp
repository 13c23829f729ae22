#include "boldcast/stereo.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <iterator>
#include <vector>

#include "boldcast/error.h"

namespace boldcast {

namespace {

// Each eye's size, and where its rows and columns go in the frame.
struct EyePlacement {
    int width, height;
    int rightX, rightY;  // the right eye's origin in the frame (the left eye's is 0, 0)
};

EyePlacement placement(StereoLayout layout, int frameWidth, int frameHeight) {
    switch (layout) {
        case StereoLayout::SideBySide: return {frameWidth / 2, frameHeight, frameWidth / 2, 0};
        case StereoLayout::TopBottom: return {frameWidth, frameHeight / 2, 0, frameHeight / 2};
        case StereoLayout::Off:
        case StereoLayout::Anaglyph: break;
    }
    return {frameWidth, frameHeight, 0, 0};
}

template <class T>
void copyEye(const T* eye, const EyePlacement& p, int x0, int y0, int frameWidth, T* out) {
    for (int y = 0; y < p.height; ++y)
        std::memcpy(out + (static_cast<size_t>(y0 + y) * frameWidth + x0) * 4, eye + static_cast<size_t>(y) * p.width * 4,
                    static_cast<size_t>(p.width) * 4 * sizeof(T));
}

uint8_t lumaOf(const uint8_t* px) { return luma709(px[0], px[1], px[2]); }
float lumaOf(const float* px) { return 0.2126f * px[0] + 0.7152f * px[1] + 0.0722f * px[2]; }

template <class T>
void compose(StereoLayout layout, const T* left, const T* right, int frameWidth, int frameHeight, T* out) {
    const EyePlacement p = placement(layout, frameWidth, frameHeight);
    if (layout != StereoLayout::Anaglyph) {
        copyEye(left, p, 0, 0, frameWidth, out);
        copyEye(right, p, p.rightX, p.rightY, frameWidth, out);
        return;
    }
    const size_t n = static_cast<size_t>(frameWidth) * frameHeight;
    for (size_t i = 0; i < n; ++i) {
        const T* l = left + 4 * i;
        const T* r = right + 4 * i;
        T* o = out + 4 * i;
        const T yr = lumaOf(r);
        o[0] = lumaOf(l);
        o[1] = yr;
        o[2] = yr;
        o[3] = std::max(l[3], r[3]);
    }
}

void addStats(RenderStats& sum, const RenderStats& eye) {
    sum.rays += eye.rays;
    sum.samples += eye.samples;
    sum.zeroOpacitySamples += eye.zeroOpacitySamples;
    sum.leaps += eye.leaps;
    sum.bricksVisibleFraction += eye.bricksVisibleFraction / 2.0;
    sum.pixelsRedrawn += eye.pixelsRedrawn;
    sum.unavoidableSamples += eye.unavoidableSamples;
    sum.reused = sum.reused && eye.reused;  // (starts true: a pair reuses when both eyes do)
}

}  // namespace

StereoLayout stereoLayoutFromName(const std::string& name, const std::string& field) {
    for (size_t i = 0; i < std::size(kStereoLayoutNames); ++i)
        if (name == kStereoLayoutNames[i]) return static_cast<StereoLayout>(i);
    throw FormatError(field, "", name, "expected off, sbs, top-bottom or anaglyph");
}

const char* stereoLayoutName(StereoLayout layout) { return kStereoLayoutNames[static_cast<int>(layout)]; }

void checkStereo(const RenderSettings& frame, const StereoSettings& stereo) {
    if (!(stereo.eyeSeparationMm >= 0) || stereo.eyeSeparationMm > kMaxEyeSeparationMm)
        throw SettingsError("", "StereoSettings::eyeSeparationMm", toString(stereo.eyeSeparationMm),
                            "must be 0.." + toString(kMaxEyeSeparationMm) + " mm");
    if (!stereo.on()) return;
    if (stereo.layout == StereoLayout::SideBySide && frame.width % 2 != 0)
        throw SettingsError("", "RenderSettings::width", toString(frame.width), "side-by-side stereo halves it: needs an even width");
    if (stereo.layout == StereoLayout::TopBottom && frame.height % 2 != 0)
        throw SettingsError("", "RenderSettings::height", toString(frame.height), "top-bottom stereo halves it: needs an even height");
    if (!frame.camera.perspective)
        throw SettingsError("", "StereoSettings::layout", stereoLayoutName(stereo.layout),
                            "needs the perspective camera (orthographic projection has no parallax)");
}

RenderSettings eyeSettings(const RenderSettings& frame, const StereoSettings& stereo, Eye eye) {
    if (!stereo.on()) throw SettingsError("", "StereoSettings::layout", "off", "a mono frame has no eyes");
    checkStereo(frame, stereo);
    const EyePlacement p = placement(stereo.layout, frame.width, frame.height);
    RenderSettings s = frame;
    s.width = p.width;
    s.height = p.height;
    s.camera.eyeOffsetMm = frame.camera.eyeOffsetMm + (eye == Eye::Left ? -0.5 : 0.5) * stereo.eyeSeparationMm;
    return s;
}

void composeStereo(StereoLayout layout, const uint8_t* left, const uint8_t* right, int frameWidth, int frameHeight, uint8_t* out) {
    compose(layout, left, right, frameWidth, frameHeight, out);
}

void composeStereo(StereoLayout layout, const float* left, const float* right, int frameWidth, int frameHeight, float* out) {
    compose(layout, left, right, frameWidth, frameHeight, out);
}

void renderStereo(CpuRenderer& renderer, const RenderSettings& frame, const StereoSettings& stereo, uint8_t* rgba,
                  RenderStats* stats, float* rgbaFloat) {
    if (!stereo.on()) {
        renderer.render(frame, rgba, stats, rgbaFloat);
        return;
    }
    const auto start = std::chrono::steady_clock::now();
    const RenderSettings eyes[2] = {eyeSettings(frame, stereo, Eye::Left), eyeSettings(frame, stereo, Eye::Right)};
    const size_t eyeValues = static_cast<size_t>(eyes[0].width) * eyes[0].height * 4;
    std::vector<uint8_t> images[2];
    std::vector<float> floats[2];
    RenderStats sum;
    sum.reused = true;
    for (int e = 0; e < 2; ++e) {
        images[e].resize(eyeValues);
        if (rgbaFloat) floats[e].resize(eyeValues);
        RenderStats eyeStats;
        renderer.render(eyes[e], images[e].data(), &eyeStats, rgbaFloat ? floats[e].data() : nullptr);
        addStats(sum, eyeStats);
    }
    // An anaglyph's pixel is two eyes' pixels: of the frame's, half of each drawn counts.
    if (stereo.layout == StereoLayout::Anaglyph) sum.pixelsRedrawn = (sum.pixelsRedrawn + 1) / 2;
    composeStereo(stereo.layout, images[0].data(), images[1].data(), frame.width, frame.height, rgba);
    if (rgbaFloat) composeStereo(stereo.layout, floats[0].data(), floats[1].data(), frame.width, frame.height, rgbaFloat);
    sum.milliseconds = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (stats) *stats = sum;
}

}  // namespace boldcast
