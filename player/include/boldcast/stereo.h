// Stereo pairs for HMD viewers, 3D TVs and cardboard viewers: the frame's layout, the
// settings of each eye (parallel cameras with off-axis frusta, Camera::eyeOffsetMm, the
// plane of zero parallax through the volume's centre) and the composition of the two
// eye images into the frame. Every backend draws each eye with its own RenderSettings
// through the same renderer object, so that what a renderer keeps from frame to frame
// serves both eyes.
#pragma once

#include <cstdint>
#include <string>

#include "boldcast/raycast.h"

namespace boldcast {

// off: mono. sbs: the left eye in the left half, the right eye in the right half, each
// at its own aspect (half the width, the full height). top-bottom: the left eye in the
// top half. anaglyph: red-cyan, both eyes the full frame.
enum class StereoLayout { Off, SideBySide, TopBottom, Anaglyph };
// Indexed by StereoLayout, the names every front end reads (`--stereo`, the URL's `stereo`).
inline constexpr const char* kStereoLayoutNames[] = {"off", "sbs", "top-bottom", "anaglyph"};

// As scene_text.h's names: FormatError(field, "", name, reason) under the front end's name.
StereoLayout stereoLayoutFromName(const std::string& name, const std::string& field);
const char* stereoLayoutName(StereoLayout layout);

inline constexpr double kDefaultEyeSeparationMm = 64.0;  // an adult's interpupillary distance
inline constexpr double kMaxEyeSeparationMm = 2.0 * kMaxEyeOffsetMm;

struct StereoSettings {
    StereoLayout layout = StereoLayout::Off;
    double eyeSeparationMm = kDefaultEyeSeparationMm;  // between the two eyes, centred on the mono camera
    bool on() const { return layout != StereoLayout::Off; }
};

// The separation's range (0..kMaxEyeSeparationMm), and, for a layout other than off,
// a frame that splits (sbs: an even width, top-bottom: an even height) and a perspective
// camera. SettingsErrors name StereoSettings::eyeSeparationMm, RenderSettings::width or
// ::height, or StereoSettings::layout (with an orthographic camera).
void checkStereo(const RenderSettings& frame, const StereoSettings& stereo);

enum class Eye { Left, Right };

// The settings that draw one eye of the frame: the frame's, at the eye's size (sbs: half
// the width, top-bottom: half the height, anaglyph: the full frame) with the camera moved
// half the separation to that side. Checks as checkStereo(); the layout must not be off.
RenderSettings eyeSettings(const RenderSettings& frame, const StereoSettings& stereo, Eye eye);

// Rec.709 luma of an 8-bit colour, Y = 0.2126 R + 0.7152 G + 0.0722 B, in integers
// (weights in 1/10000, rounded half up) so that every backend gives the same byte.
inline uint8_t luma709(uint8_t r, uint8_t g, uint8_t b) {
    return static_cast<uint8_t>((2126u * r + 7152u * g + 722u * b + 5000u) / 10000u);
}

// The two eye images (premultiplied RGBA, row 0 at the top, each of eyeSettings' size)
// into the frame of frameWidth × frameHeight pixels. Anaglyph: red the left eye's luma,
// green and blue the right eye's, alpha the larger of the two alphas (the luma of a
// premultiplied colour is at most its alpha, so the result stays premultiplied).
void composeStereo(StereoLayout layout, const uint8_t* left, const uint8_t* right, int frameWidth, int frameHeight, uint8_t* out);
// The same for float images (the renderer's unquantized output), luma in float.
void composeStereo(StereoLayout layout, const float* left, const float* right, int frameWidth, int frameHeight, float* out);

// The whole stereo frame by the CPU renderer: each eye rendered, then composed. stats:
// both eyes' counts summed (pixels drawn: of the frame's, so an anaglyph's, whose every
// pixel is two eyes', count half), the mean of their visible-brick fractions, reused when
// both eyes were, and in `milliseconds` the wall time of the whole frame (both eyes and the
// composition).
// rgbaFloat, when given, as CpuRenderer::render's. With the layout off, one mono render.
void renderStereo(CpuRenderer& renderer, const RenderSettings& frame, const StereoSettings& stereo, uint8_t* rgba,
                  RenderStats* stats = nullptr, float* rgbaFloat = nullptr);

}  // namespace boldcast
