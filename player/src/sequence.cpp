// The frames of a sequence and its statistics file.
#include "boldcast/sequence.h"

#include <algorithm>

#include "boldcast/atomic_file.h"
#include "boldcast/error.h"

namespace boldcast {

namespace {

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v[v.size() / 2];
}

}  // namespace

Json statsJson(const SequenceStats& st, int width, int height, bool skip, bool ert, const Json& extra) {
    const std::vector<double>& ms = st.msPerFrame;
    const int frames = static_cast<int>(ms.size());
    Json j = Json::object();
    j.set("frames", frames);
    j.set("width", width);
    j.set("height", height);
    const double med = median(ms);
    j.set("fps_median", med > 0 ? 1000.0 / med : 0.0);
    Json m = Json::object();
    m.set("min", ms.empty() ? 0.0 : *std::min_element(ms.begin(), ms.end()));
    m.set("median", med);
    m.set("max", ms.empty() ? 0.0 : *std::max_element(ms.begin(), ms.end()));
    j.set("ms_per_frame", m);
    j.set("rays", static_cast<unsigned long long>(st.rays));
    j.set("samples_total", static_cast<unsigned long long>(st.samples));
    j.set("samples_per_ray_mean", st.rays ? static_cast<double>(st.samples) / static_cast<double>(st.rays) : 0.0);
    j.set("bricks_visible_fraction", frames ? st.visibleFractionSum / frames : 0.0);
    j.set("zero_opacity_samples", static_cast<unsigned long long>(st.zeroOpacitySamples));
    j.set("skip", skip);
    j.set("ert", ert);
    // Reuse at a still view (RenderSettings::reuse): of all the frames' pixels, those drawn;
    // the frames that kept pixels of an earlier one; the samples no reuse could avoid.
    const double pixels = static_cast<double>(width) * static_cast<double>(height) * frames;
    j.set("pixels_redrawn_fraction", pixels > 0 ? static_cast<double>(st.pixelsRedrawn) / pixels : 0.0);
    j.set("reused_frames", st.reusedFrames);
    j.set("samples_unavoidable", static_cast<unsigned long long>(st.unavoidableSamples));
    for (const auto& [key, value] : extra.members()) j.set(key, value);
    return j;
}

void checkStartTime(const RenderSettings& s, const BcvFile& file) {
    const int64_t steps = std::max<int64_t>(file.timesteps(), 1);
    if (s.time < 0 || s.time >= steps)
        throw SettingsError("", "RenderSettings::time", toString(s.time),
                            "outside 0.." + toString(steps - 1) + " of " + file.path());
}

double sequenceAzimuth(double azimuth0, int f, int frames, double orbitDeg) {
    return azimuth0 + (frames > 1 ? orbitDeg * f / frames : 0.0);
}

int64_t sequenceTime(int64_t time0, int f, int timeStep, int64_t steps) {
    return (time0 + static_cast<int64_t>(f) * timeStep) % steps;
}

void SequenceStats::add(const RenderStats& frame) {
    msPerFrame.push_back(frame.milliseconds);
    rays += frame.rays;
    samples += frame.samples;
    zeroOpacitySamples += frame.zeroOpacitySamples;
    visibleFractionSum += frame.bricksVisibleFraction;
    pixelsRedrawn += frame.pixelsRedrawn;
    reusedFrames += frame.reused ? 1 : 0;
    unavoidableSamples += frame.unavoidableSamples;
}

void writeStatsJson(const std::string& path, const SequenceStats& stats, int width, int height, bool skip, bool ert,
                    const Json& extra) {
    AtomicFile::writeWhole(path, statsJson(stats, width, height, skip, ert, extra).dump(2) + "\n");
}

}  // namespace boldcast
