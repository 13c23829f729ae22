// The raycasting core: camera, scene settings, and the CPU renderer (the
// fallback on machines without a usable GPU, the batch renderer, and the test
// oracle for the GL player); which cells can be skipped is SkipGrid's.
//
// World space is the structural grid's (RAS+, mm); rays march in the brick
// grid's continuous index space (voxel centres at integers). Samples lie at
// t₀ + k·Δt along each ray (t in voxels from the volume-box entry), whether or
// not cells are skipped, and a skipped cell is one where every sample would
// have zero opacity — so skipping changes no pixel.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/error.h"
#include "boldcast/lut.h"
#include "boldcast/render_shared.h"
#include "boldcast/transfer.h"

namespace boldcast {

// Orbit camera around the volume's centre. Default view (all zero): the
// viewer in front of the face, looking toward posterior, superior up, right
// of the subject on the image's left (radiological would be the mirror).
// azimuth: degrees about the superior axis, positive turning the viewer
// toward the subject's right; elevation: degrees above the axial plane.
// zoom: > 1 magnifies; pan: in units of the view's half height.
// eyeOffsetMm: one eye of a stereo pair (boldcast/stereo.h), moved this far along the
// camera's right (negative: left) with the same forward direction and an off-axis
// frustum whose plane of zero parallax passes through the volume's centre; 0 is mono.
struct Camera {
    double azimuthDeg = 0.0, elevationDeg = 0.0, zoom = 1.0, panX = 0.0, panY = 0.0;
    bool perspective = true;
    double fovDeg = 30.0;
    double eyeOffsetMm = 0.0;
};
inline constexpr double kMaxEyeOffsetMm = 100.0;  // half the widest stereo pair (stereo.h)

// Half-space kept by a clip plane: points p (world, mm) with dot(normal, p) <= offset.
struct ClipPlane {
    Vec3 normal{};
    double offset = 0.0;
};

struct RenderSettings {
    int width = 512, height = 512;
    int mode = shared::kModeCombined;
    int blend = shared::kBlendAdditive;
    double windowLo = 0.0, windowHi = 0.0;  // both 0: the file's display window (else the value range)
    OpacityTf tf;                           // empty: the "translucent" preset
    ColourLut lut;                          // empty name: "gray"
    double thresholdPos = -1.0, thresholdNeg = -1.0;  // < 0: the file's default display threshold
    ColourLut posLut, negLut;               // empty names: "warm", "cool"
    double activityOpacity = 1.0;           // gain on the activity opacity, 0..4
    double step = 1.0;                      // voxels
    double ert = shared::kDefaultErt;
    bool useErt = true;
    bool skip = true;
    // At a still view (every setting but the time as in one of the last frames), redraw only
    // what the time step can change and keep the rest of that frame (boldcast/reuse.h has
    // the rules). The images are identical either way; false redraws every pixel.
    bool reuse = true;
    std::vector<ClipPlane> clips;
    int64_t time = 0;
    Camera camera;
};

// A render setting out of its range, or one the file cannot meet. It names the
// field as the code spells it ("RenderSettings::step"), the value and why; a front
// end that exposes the field under another name (cmd/: "--step") maps it for its
// users. The message reads "[file: ]field = value: reason".
class SettingsError : public FormatError {
public:
    SettingsError(std::string file, std::string field, std::string value, std::string reason)
        : FormatError(file.empty() ? field : file, file.empty() ? "" : field, value, reason),
          file_(std::move(file)), field_(std::move(field)), value_(std::move(value)), reason_(std::move(reason)) {}

    const std::string& settingsFile() const { return file_; }  // empty when the setting is wrong for any file
    const std::string& settingsField() const { return field_; }
    const std::string& settingsValue() const { return value_; }
    const std::string& reason() const { return reason_; }

private:
    std::string file_, field_, value_, reason_;
};

// The checks that need no file: size, step, ERT, activity gain, the number of clip
// planes, the window's order, the mode and the eye offset; throws SettingsError. resolveSettings() (view.h) runs them
// before those against the file; a front end that must know the settings are sound
// before it opens anything (the player sizes its window from them) calls this.
void checkSettings(const RenderSettings& settings);

struct RenderStats {
    uint64_t rays = 0;           // rays that hit the volume box
    uint64_t samples = 0;        // samples classified
    uint64_t zeroOpacitySamples = 0;  // of those, opacity exactly 0 (what perfect skipping would remove)
    uint64_t leaps = 0;          // empty-space leaps (the CPU renderer's; 0 from a backend that does not count them)
    double bricksVisibleFraction = 0.0;  // of the file's bricks, those with a cell to sample (see SkipGrid)
    double milliseconds = 0.0;
    // Reuse (RenderSettings::reuse): the pixels drawn, of width·height (all of them in a
    // frame that reuses nothing), and whether the frame kept pixels of an earlier one.
    uint64_t pixelsRedrawn = 0;
    bool reused = false;
    // Of `samples`, those on rays whose pixel shows activity at this step or at the frame
    // reused, from the first cell where activity can ever be visible on (every sample of a
    // frame that reuses nothing): what no reuse rule can avoid classifying (the CPU
    // renderer's; 0 from a backend that does not count them).
    uint64_t unavoidableSamples = 0;
};

class CpuRenderer {
public:
    explicit CpuRenderer(std::shared_ptr<const BcvFile> file);
    ~CpuRenderer();
    CpuRenderer(const CpuRenderer&) = delete;
    CpuRenderer& operator=(const CpuRenderer&) = delete;

    const BcvFile& file() const { return *file_; }
    // Renders into rgba (width·height·4 bytes, row 0 at the top); multi-threaded.
    // rgbaFloat, when given (width·height·4 floats), receives the same image before
    // 8-bit quantization (premultiplied colour and opacity in [0, 1]), for EXR output.
    void render(const RenderSettings& settings, uint8_t* rgba, RenderStats* stats = nullptr, float* rgbaFloat = nullptr);
    // The settings with every default resolved against the file (window, TF, LUTs, thresholds).
    RenderSettings resolved(const RenderSettings& settings) const;

    // A ray leaps over empty space only from an empty cell of at least this edge (voxels);
    // smaller gaps it steps through, fetching nothing where a whole step is empty. A
    // leap is a chain of dependent loads and a mispredicted exit, a step in empty
    // cells a few independent instructions, so on real heads this default beats leaping
    // from 16-voxel cells (bench/README.md has the figures). Images and sample counts do
    // not depend on it; the tests lower it to leap on small volumes.
    static constexpr int kDefaultLeapVoxels = 64;
    void setLeapVoxels(int voxels);

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    std::shared_ptr<const BcvFile> file_;
};

}  // namespace boldcast
