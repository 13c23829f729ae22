// The pieces the cohort reports are made of: what a run's .bcv says (its peak, the time
// course there, its censoring and motion), its pictures as PNG bytes, the SVG plots,
// and the HTML text helpers. report_participant.cpp and report_group.cpp put them
// together into pages.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "boldcast/affine.h"
#include "boldcast/annotation.h"
#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/raycast.h"
#include "boldcast/report.h"

namespace boldcast::report {

// Text for HTML element content and attribute values alike: & < > " ' as entities.
std::string escapeHtml(const std::string& text);
// RFC 4648 base64 (with padding).
std::string base64(const std::vector<uint8_t>& bytes);
// A number in the shortest form that reads back to the same double (as JSON writes it).
std::string exactNumber(double v);
// A number for people: `digits` significant digits, no exponent for everyday sizes.
std::string shortNumber(double v, int digits = 3);

// What a run's .bcv says, for the pictures and the plots.
struct RunAnalysis {
    int64_t timesteps = 0;
    double tr = 0.0;
    std::string units;                   // as the file records it ("z", "psc", "diff")
    double thresholdPos = 0.0, thresholdNeg = 0.0;  // the display thresholds (the file's defaults)
    std::vector<uint64_t> suprathreshold;  // per step: voxels with activity >= thrPos or <= -thrNeg
    int64_t peakStep = 0;                // the step with the most supra-threshold voxels (the first of equals)
    // The peak voxel: the one with the largest |activity| over the run (the first of equals
    // in step order, then voxel order). None when every voxel is 0 at every step.
    bool hasPeak = false;
    std::array<int64_t, 3> peakVoxel{};  // functional grid index
    Vec3 peakWorld{};                    // its centre, world mm (RAS+)
    double peakValue = 0.0;              // signed: the activity of largest magnitude there
    int64_t peakValueStep = 0;           // the step it is at
    std::vector<double> timeCourse;      // the peak voxel's activity at each step (empty without a peak or when not asked for)
    std::vector<RunEvent> events;        // the file's activity.events
    // The file's censoring and motion records (annotation.h's fileMotion); with `motion`,
    // one framewise displacement a step.
    FileMotion motion;
};
// Reads every step of `file` (in parallel), and again for the peak voxel's time course
// unless `timeCourse` is false (the group's table needs only the peak). Throws
// FormatError naming the file and the metadata field when activity.censored or motion
// is malformed.
RunAnalysis analyseRun(const BcvFile& file, bool timeCourse = true);

// A picture as the bytes of an RGB PNG (the renderer's premultiplied colour over black).
struct Picture {
    std::vector<uint8_t> png;
    int width = 0, height = 0;
};
// The same scene for every subject (docs/cohorts.md): from the subject's left
// (azimuth -90, elevation 10), brain opacity, activity over anatomy, cut away up to the
// sagittal plane through the peak voxel (x >= its x is kept); no cut without a peak.
RenderSettings cutawayScene(const BcvFile& file, const RunAnalysis& run, int size);
// The page's cut-away and, shrunk, the index's thumbnail (480 / 3 = 160 pixels).
constexpr int kCutawaySize = 480;
constexpr int kThumbnailShrink = 3;
// The scene at the peak step, size × size, unannotated: premultiplied RGBA.
std::vector<uint8_t> renderCutaway(CpuRenderer& renderer, const RunAnalysis& run, int size);
// That image with every annotation drawn (colour bar, time stamp, orientation letters, and
// the motion strip when the file records motion).
Picture annotatedCutaway(CpuRenderer& renderer, const RunAnalysis& run, std::vector<uint8_t> rgba, int size);
// That image shrunk `shrink` times (each pixel the mean of a shrink² block) with the colour
// bar of the smaller size.
Picture cutawayThumbnail(CpuRenderer& renderer, const RunAnalysis& run, const std::vector<uint8_t>& rgba, int size, int shrink);
// The steps a contact sheet shows: `tiles` of them (fewer in a shorter run) evenly spread
// over the run, the first and the last included.
std::vector<int64_t> sheetSteps(int64_t timesteps, int tiles);
// The cut-away scene at `steps`, tiles of tileSize² in a grid, with each tile's time stamp,
// one colour bar and one set of orientation letters.
Picture renderContactSheet(CpuRenderer& renderer, const RunAnalysis& run, const std::vector<int64_t>& steps, int tileSize);
// What the group's row shows of a run whose .bcv can be read.
struct RowFigures {
    double peakValue = 0.0;  // RunAnalysis::peakValue (0 for a run without activity)
    std::string units;
    bool censoring = false;  // prep censored by FD (fd_censor_mm): the fraction is measured, else n/a
    int64_t censoredSteps = 0, timesteps = 0;
    Picture thumbnail;
};
RowFigures rowFigures(CpuRenderer& renderer, const RunAnalysis& run, const std::vector<uint8_t>& cutaway);
// Kept by the participant's page for the index made later in the same process
// (`boldcast bids ... group` writes the pages that are out of date, then the index), so
// that a run is not read and drawn twice. Keyed by the .bcv's path, size and
// modification time: a file written since is read again.
void keepRowFigures(const std::string& bcvPath, const RowFigures& figures);
bool keptRowFigures(const std::string& bcvPath, RowFigures& figures);

// <img> with the picture as a data: URI.
std::string imgTag(const Picture& picture, const std::string& cssClass, const std::string& alt);

// Inline SVG: the peak voxel's activity over time (one point a step) with the display
// thresholds, the task events shaded and the censored steps marked.
std::string timeCourseSvg(const RunAnalysis& run);
// Inline SVG: the framewise displacement over time, the --fd-censor line and the censored
// steps marked (run.hasMotion only).
std::string motionSvg(const RunAnalysis& run);
// Inline SVG: three of the six motion parameters over time, one polyline each with its
// column's name in the legend (`data-values`: the file's numbers; the line plots them
// times `data-scale`), the censored steps marked: the translations in mm, or the rotations
// in degrees (the file's radians × 180/π). run.motion.hasParameters only.
std::string motionParametersSvg(const RunAnalysis& run, bool rotations);

// Prep's figures from its summary, when present.
struct PrepFigures {
    bool hasSeconds = false, hasPeakRss = false, hasCensoredFraction = false, hasCensoredVolumes = false;
    double seconds = 0.0, peakRssBytes = 0.0, censoredFraction = 0.0;
    int64_t censoredVolumes = 0;
};
// From RunRecord::prepSummary (null or an object); a present member of the wrong type is
// a FormatError naming `source` and the member.
PrepFigures prepFigures(const Json& summary, const std::string& source);

// A participant label as BIDS spells it (letters and digits, no sub- prefix); throws
// FormatError naming it otherwise, before it becomes part of a file name.
void checkParticipantLabel(const std::string& participant);

// The record's folder-relative output path under outputDir.
std::string outputPath(const std::string& outputDir, const std::string& relative);
// "sub-01_task-motor" -> "sub-01.html#sub-01_task-motor": the run's section of its page.
std::string participantPage(const RunRecord& run);
// A page's start (doctype, title, the style both pages share, <body>) and its end.
std::string pageStart(const std::string& title);
std::string pageEnd();

}  // namespace boldcast::report
