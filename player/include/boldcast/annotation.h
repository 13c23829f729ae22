// The picture's own legend: a colour bar of the activity maps with the thresholds
// marked and the file's units, a time stamp (seconds, step, and the condition when the
// file records the events), and orientation letters (L/R/A/P/S/I) that follow the
// world, not the file's voxel order. The layout is plain data (pixel rectangles with
// RGBA8 colours, text with an anchor and a size) computed here, in the portable core,
// so that every front end draws the same picture (boldcast render's OpenImageIO drawing,
// the desktop player's ImGui draw list, the web page's 2D canvas); nothing
// here needs a font.
//
// Coordinates are pixels of the image, x to the right, y down, (0, 0) the top-left
// corner of the top-left pixel.
//
// The colour bar is vertical, at the right edge: from top to bottom the positive map
// from its top (an activity of 2 × thrPos and above, where the renderer's level
// saturates: render_shared.h activityLevel) down to its first entry (thrPos), a neutral
// band for the values between the thresholds (not to scale: nothing there is drawn),
// then the negative map from its first entry (-thrNeg) down to its top (-2 × thrNeg and
// below). The end rows are exactly the tables' end entries; the rows between take the
// entry the renderer takes for that level (tableIndex). Ticks mark the thresholds and
// the two ends.
//
// The inference legend, when prep recorded which test made the map (activity.inference: its
// "legend" line, or one composed from its fields, as inferenceLegend gives it, in plain ASCII):
// under the colour bar in the bottom-right corner, in lines of a smaller font
// (AnnotationMetrics::inferenceSize), right-aligned at the bar's right edge, the last line on
// the bottom margin, the first below the bar's lowest tick label and the time stamp. Each clause
// (split after ", " outside parentheses) starts a line; the text is wrapped at its spaces (a word
// wider than a line is cut) to the narrowest width, from the
// bar strip's own (inside its margins) up to the picture's, at which the lines fit that height;
// where that is wider than the strip, the motion strip ends a margin left of the lines and
// letters that would land on them keep above them. None in a picture too small for it at any
// width, and none for a file without the record (the picture is then exactly as before).
//
// The time stamp reads "t = 34.0 s   step 17/125": t = step × TR, the seconds from the
// first kept volume (the volumes --skip-volumes dropped are not counted), and the step
// index 0-based out of the last index, as the player's time slider shows it. When the
// file records its events (prep's activity.events), a second line names the conditions
// whose [onset, onset + duration) overlaps the volume's [t, t + TR), or "rest". At a step
// prep censored (activity.censored, --fd-censor) a further line reads "censored (FD 1.3 mm)",
// the volume's framewise displacement from the file's motion record: its activity is not
// an estimate (design-free: 0; events: the model's prediction).
//
// The motion strip, when the file has a motion record with framewise displacements (or
// the six parameters, from which Power's displacement is taken): a chart along the bottom
// edge, left of the colour bar's strip, one bar a step standing on the chart's floor, its
// height FD / scale of the chart's height, the scale max(largest FD, fd_censor_mm). Bars of
// censored steps are red, the others grey-blue; the current step's column is lit behind
// its bar; the censor level is a thin line across. Above the chart, at its left, "FD 0.31
// mm" (the current step's) and at its right the scale's top ("1.26 mm"). Where the run has
// more steps than the chart has pixel columns, a column is a run of steps and shows the
// largest FD among them (red when any is censored). The letters keep clear of it. None in a
// picture too narrow for the two labels side by side or too short to keep below the time stamp.
//
// The orientation letters: each world axis (R = +x, A = +y, S = +z, RAS+ mm) is taken
// through the renderer's own rays (viewRays in brick index space, mapped back to the
// world by the brick space's indexToWorld) to the direction it points on screen, and its
// two letters sit where that direction from the image centre meets the edge, one at
// each end; letters that would overlap share one label. An axis within 20 degrees of the
// view direction gets no letter. With the default camera (the viewer facing the subject)
// the subject's right is on the image's left: the letters, not a convention, say which
// side is which.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/raycast.h"

namespace boldcast {

using Rgba8 = std::array<uint8_t, 4>;  // straight (not premultiplied) colour and opacity

struct PixelRect {
    float x = 0, y = 0, w = 0, h = 0;
};

// A rectangle filled with one colour, drawn "over" what lies under it.
struct AnnotationFill {
    PixelRect rect;
    Rgba8 colour{};
};

// Where a text's anchor point (x, y) lies on its box: horizontally its left end, centre
// or right end; vertically its top, centre or bottom (of the text's box, as the drawing's
// font measures it).
enum class AlignX { Left, Centre, Right };
enum class AlignY { Top, Centre, Bottom };

struct AnnotationText {
    std::string text;  // plain ASCII (the player's ImGui font has no more)
    float x = 0, y = 0;
    float size = 12;  // pixel height of the font
    AlignX alignX = AlignX::Left;
    AlignY alignY = AlignY::Top;
    Rgba8 colour{255, 255, 255, 255};
    // Drawn first, one pixel right and down, so that the text reads on any background
    // (alpha 0: none).
    Rgba8 shadow{0, 0, 0, 255};
};

struct BarTick {
    double value = 0.0;  // the activity value it marks
    float y = 0;         // its row's centre
    std::string label;
};

struct ColourBarLayout {
    bool shown = false;       // false for a file without activity or a mode that draws none
    PixelRect rect;           // the coloured column, one row a pixel
    int positiveRows = 0, neutralRows = 0, negativeRows = 0;  // from the top
    std::vector<Rgba8> rows;  // the colour of each row, top to bottom (rect.h of them)
    double thrPos = 0.0, thrNeg = 0.0;
    std::vector<BarTick> ticks;  // top end, thrPos, -thrNeg, bottom end
    std::string units;           // "z", "% signal change", "difference", or the file's word
    // prep's inference legend in plain ASCII ("" for a file without the record) and its lines as
    // drawn, top first (none where the picture has no room for them).
    std::string inferenceLegend;
    std::vector<std::string> inference;
    PixelRect inferenceRect;  // the lines' box, by the layout's estimate of their widths
    float inferenceSize = 0;  // their font's pixel height
};

struct TimeStampLayout {
    bool shown = false;
    double seconds = 0.0;
    int64_t step = 0, lastStep = 0;
    bool hasEvents = false;             // the file records its events
    std::vector<std::string> conditions;  // active at this step (empty: rest)
    bool censored = false;              // prep left this step out of its estimates
    double framewiseDisplacement = -1;  // mm, at this step (-1: the file records none)
    std::vector<std::string> lines;     // what is drawn, top line first
};

// A bar of the motion strip: the steps [firstStep, lastStep] (one step unless the run has more
// steps than the chart has pixel columns).
struct MotionBar {
    PixelRect rect;                     // stands on the chart's floor; h 0 where FD is n/a
    int64_t firstStep = 0, lastStep = 0;
    double framewiseDisplacement = 0;   // mm, the largest of its steps' (NaN: n/a for all)
    bool censored = false;              // any of its steps
};

struct MotionStripLayout {
    bool shown = false;
    PixelRect rect;          // the chart: bars from its bottom edge up to its top (the scale)
    double scaleMm = 0;      // the FD at the chart's top: max(largest FD, fd_censor_mm)
    std::vector<MotionBar> bars;  // left to right
    int64_t step = 0;        // the current step
    PixelRect cursor;        // its column, the chart's height
    double framewiseDisplacement = -1;  // mm, at the current step (-1: n/a)
    bool hasCensorLine = false;
    float censorY = 0;       // the censor level's row (the line is one pixel, from censorY)
    std::string label;       // "FD 0.31 mm" or "FD n/a", above the chart at its left
    std::string scaleLabel;  // "1.26 mm", above the chart at its right
};

// One label at the edge: usually one letter; where two axes point the same way on screen
// (an azimuth between the cardinal ones seen level, say), their letters together, the
// axis that points more nearly along the screen first ("RP": mostly right, also posterior).
struct OrientationLetter {
    std::string text;
    float x = 0, y = 0;    // the label's centre
    float dx = 0, dy = 0;  // the unit direction on screen its first axis points (y down)
};

struct AnnotationLayout {
    ColourBarLayout bar;
    TimeStampLayout time;
    std::vector<OrientationLetter> letters;
    MotionStripLayout motion;
    // Everything above as primitives, in drawing order: fills, then texts.
    std::vector<AnnotationFill> fills;
    std::vector<AnnotationText> texts;
};

// Which parts to lay out.
struct AnnotationParts {
    bool colourBar = true, timeStamp = true, orientation = true;
    bool motion = true;  // the motion strip (drawn only for a file with a motion record)
};

// The sizes everything scales by: from the smaller side of the image, the bar's height
// and the motion chart's from its height.
struct AnnotationMetrics {
    float fontSize, margin, barWidth, barHeight, tickLength, motionHeight;
    float inferenceSize;  // the inference legend's font
};
AnnotationMetrics annotationMetrics(int width, int height);

// "z" -> "z", "psc" -> "% signal change", "diff" -> "difference"; another word as it is.
std::string unitsLabel(const std::string& units);

// A file's text as plain ASCII for the fonts that have no more: a few signs spelt out
// ("\u03c7\u00b2" -> "chi2", "\u2265" -> ">=", "\u00d7" -> "x", "\u2212" and dashes -> "-"),
// any other character outside ASCII (or a byte that is not UTF-8) "?", a control character a space.
std::string asciiText(const std::string& utf8);

// prep's inference record, activity.inference: which test made the activity map shown.
// Numbers are NaN where the file gives null or leaves them out. A malformed entry is a
// FormatError naming it.
struct FileInference {
    bool present = false;   // the file has the record (files from before it have none)
    std::string method;     // "t" (|t| > --t-threshold), "p", "fdr", "cluster", "power" (design-free)
    std::string statistic;  // "t" (events mode) or "chi2" (design-free: mean squared activity)
    static constexpr double kNone = std::numeric_limits<double>::quiet_NaN();
    double df = kNone, effectiveSamples = kNone, cut = kNone, p = kNone, q = kNone;
    double clusterP = kNone, clusterMinVoxels = kNone, permutations = kNone;
    std::string prewhitening;  // "AR(1)" ... or "none"
    std::string legend;        // prep's line, as the file has it ("" when it gives none)
};
FileInference fileInference(const BcvFile& file);

// The legend line: the record's own, else composed from its fields, e.g. "|t|>3.52 p<0.00043
// df113, FDR q<0.05, AR(1)" or "power>1.52 p<0.001 n_eff 58.3"; "" without a record. As the
// file spells it (asciiText for a font that has ASCII only).
std::string inferenceLegend(const FileInference& inference);

// A condition of the run (prep's activity.events: seconds from the first kept volume).
struct RunEvent {
    double onset = 0.0, duration = 0.0;
    std::string trialType;
};
// The events the file records, or none (a file from before prep recorded them, or a
// run without an events table). A malformed entry is a FormatError naming it.
std::vector<RunEvent> fileEvents(const BcvFile& file);
// prep's censoring and motion records, as the file has them: activity.censored (step
// indices, sorted, each once) and the `motion` object {framewise_displacement: [mm, null
// for n/a], fd_censor_mm: mm | null, confound_columns: [names]}. A malformed entry, or a
// censored index outside the run's steps, is a FormatError naming it. The one reader of
// these records: the players' time stamps and the cohort reports.
// With realignment (prep --realign) or a confounds table with the six motion columns, the
// object also has `parameters` {trans_x, trans_y, trans_z: [mm], rot_x, rot_y, rot_z:
// [radians]}, one a step, and `source`: "realignment" (prep's estimates) or "confounds" (the
// table's columns).
struct FileMotion {
    std::vector<int64_t> censored;
    bool hasMotion = false;                    // the file has a `motion` object
    std::vector<double> framewiseDisplacement;  // as many as the file gives; NaN where n/a
    bool hasFdCensor = false;
    double fdCensorMm = 0.0;
    std::vector<std::string> confoundColumns;
    bool hasParameters = false;
    std::array<std::vector<double>, 6> parameters;  // trans_x, trans_y, trans_z, rot_x, rot_y, rot_z: one a step
    std::string source;                              // "realignment", "confounds" or "" (not recorded)
};
FileMotion fileMotion(const BcvFile& file);

// Whether prep censored `step` and its framewise displacement in mm (-1 when the file
// has none for it), from fileMotion.
struct StepMotion {
    bool censored = false;
    double framewiseDisplacement = -1;
};
StepMotion stepMotion(const BcvFile& file, int64_t step);

// The conditions whose [onset, onset + duration) overlaps [t, t + tr), each once, in
// the order of their first event; an event of no trial type is "task".
std::vector<std::string> activeConditions(const std::vector<RunEvent>& events, double t, double tr);

// Where world vector `world` (mm, RAS+) points on screen for the camera of `resolved`,
// through the renderer's rays of `file`: its components along the image's x (right) and
// y (down) axes, in mm, so that a vector along the line of sight has length 0.
std::array<double, 2> screenDirection(const BcvFile& file, const RenderSettings& resolved, const Vec3& world);

// The layout of `parts` over an image of resolved.width × resolved.height pixels.
// `resolved`: resolveSettings()'s result for `file` (thresholds, maps, time, camera).
AnnotationLayout annotationLayout(const BcvFile& file, const RenderSettings& resolved, const AnnotationParts& parts = {});

// A contact sheet of `tiles.size()` tiles (resolved settings, one a tile, all of one size)
// in `cols` columns, set in a frame: one colour bar in a strip on the right and, when
// the tiles share one camera (`lettersPerTile` false), one set of letters in a band
// around the tiles, where no tile's content or time stamp lies; each tile gets its time
// stamp (and with `lettersPerTile` its own letters) inside it, but no motion strip (a
// tile is too small for one; its time stamp says when it is censored). The bar's strip widens,
// up to half the tiles' width, where the inference legend needs it to fit below the bar. Tile i's top-left pixel
// is at (tilesX + (i % cols)·tile width, tilesY + (i / cols)·tile height).
struct SheetLayout {
    int width = 0, height = 0;  // of the whole sheet, frame included
    int tilesX = 0, tilesY = 0;
    AnnotationLayout layout;
};
SheetLayout contactSheetLayout(const BcvFile& file, const std::vector<RenderSettings>& tiles, int cols, bool lettersPerTile);

// The layout moved by (dx, dy) pixels (onto a contact sheet's tile): every primitive and
// position.
void offsetLayout(AnnotationLayout& layout, float dx, float dy);

// `from`'s parts and primitives added to `into`'s, drawn after them (a contact sheet: one
// layout of the tiles' time stamps, the sheet's bar and letters).
void appendLayout(AnnotationLayout& into, const AnnotationLayout& from);

}  // namespace boldcast
