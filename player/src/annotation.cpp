// The annotation layout: colour bar, time stamp, orientation letters and motion strip as plain data.
#include "boldcast/annotation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <limits>
#include <utility>

#include "boldcast/error.h"
#include "boldcast/render_shared.h"
#include "boldcast/view.h"

namespace boldcast {

namespace {

constexpr Rgba8 kNeutral{64, 64, 64, 255};   // the band between the thresholds: nothing is drawn there
constexpr Rgba8 kFrame{200, 200, 200, 255};  // the bar's frame and its ticks
// An axis within this angle of the view direction points nowhere on screen to speak of.
constexpr double kAlongViewDegrees = 20.0;
// The motion strip: a dark veil under the chart so that it reads on any background.
constexpr Rgba8 kMotionBack{0, 0, 0, 110};
constexpr Rgba8 kMotionBar{150, 175, 210, 255};
constexpr Rgba8 kMotionCensored{235, 64, 52, 255};
constexpr Rgba8 kMotionCursor{255, 255, 255, 170};
constexpr Rgba8 kMotionCensorLine{255, 170, 60, 255};

constexpr std::array<const char*, 6> kMotionParameterNames = {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"};

// The displacement of each step for the motion strip: the file's, or from the parameters when
// it records none; NaN where n/a (and past the end of a shorter record).
std::vector<double> stepDisplacements(const BcvFile& file, const FileMotion& m) {
    std::vector<double> fd = m.framewiseDisplacement;
    if (fd.empty() && m.hasParameters) {
        // Power et al. (2012), as prep computes it: rotations as arcs on a 50 mm sphere, 0 for the first volume.
        fd.assign(static_cast<size_t>(file.timesteps()), 0.0);
        for (size_t t = 1; t < fd.size(); ++t) {
            double sum = 0.0;
            for (size_t p = 0; p < 6; ++p) sum += (p < 3 ? 1.0 : 50.0) * std::fabs(m.parameters[p][t] - m.parameters[p][t - 1]);
            fd[t] = sum;
        }
    }
    fd.resize(static_cast<size_t>(std::max<int64_t>(0, file.timesteps())), std::numeric_limits<double>::quiet_NaN());
    return fd;
}

Rgba8 lutColour(const ColourLut& lut, float level) {
    const auto& c = lut.rgb[static_cast<size_t>(shared::tableIndex(level))];
    return {c[0], c[1], c[2], 255};
}

std::string number(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

// Seconds with as many decimals as the TR needs (1 for 2.0 s, 2 for 0.72 s, at most 3).
std::string seconds(double t, double tr) {
    int decimals = 1;
    while (decimals < 3 && std::fabs(tr * std::pow(10.0, decimals) - std::round(tr * std::pow(10.0, decimals))) > 1e-6) ++decimals;
    char buf[48];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, t);
    return buf;
}

// The width of a text in the layout's estimate (the fonts' average advance), for
// keeping parts apart; the drawing measures with its own font.
float textWidth(const std::string& s, float size) { return 0.6f * size * static_cast<float>(s.size()); }

// A count as a whole number, or with one decimal where it has a fraction (a df of 112.7).
std::string count(double v) {
    char buf[48];
    std::snprintf(buf, sizeof buf, v == std::floor(v) ? "%.0f" : "%.1f", v);
    return buf;
}

// `text` in lines no wider than `width` at `size`: broken at its spaces, a word wider than a
// line cut into pieces that fit.
std::vector<std::string> wrapWords(const std::string& text, float width, float size) {
    const size_t perLine = std::max<size_t>(1, static_cast<size_t>(std::floor(width / textWidth("x", size) + 1e-4f)));
    std::vector<std::string> lines;
    std::string line;
    size_t at = 0;
    while (at < text.size()) {
        if (text[at] == ' ') {
            ++at;
            continue;
        }
        const size_t end = std::min(text.find(' ', at), text.size());
        std::string word = text.substr(at, end - at);
        at = end;
        if (!line.empty() && line.size() + 1 + word.size() <= perLine) {
            line += " " + word;
            continue;
        }
        if (!line.empty()) lines.push_back(line);
        for (line.clear(); word.size() > perLine; word.erase(0, perLine)) lines.push_back(word.substr(0, perLine));
        line = word;
    }
    if (!line.empty()) lines.push_back(line);
    return lines;
}

ColourBarLayout colourBar(const BcvFile& file, const RenderSettings& s, const AnnotationMetrics& m) {
    ColourBarLayout b;
    b.shown = file.timesteps() > 0 && (s.mode == shared::kModeCombined || s.mode == shared::kModeActivity);
    if (!b.shown) return b;
    b.thrPos = s.thresholdPos;
    b.thrNeg = s.thresholdNeg;
    const Json& act = file.metadata()["activity"];
    b.units = asciiText(unitsLabel(act.find("units") && (*act.find("units")).isString() ? act["units"].asString() : ""));
    b.inferenceLegend = asciiText(inferenceLegend(fileInference(file)));
    const int rows = static_cast<int>(m.barHeight);
    b.neutralRows = std::max(2, static_cast<int>(std::lround(rows * 0.1)));
    b.positiveRows = std::max(2, (rows - b.neutralRows) / 2);
    b.negativeRows = b.positiveRows;
    const int total = b.positiveRows + b.neutralRows + b.negativeRows;
    const float W = static_cast<float>(s.width), H = static_cast<float>(s.height);
    b.rect = {W - m.margin - m.barWidth, std::round((H - static_cast<float>(total)) / 2), m.barWidth, static_cast<float>(total)};
    // The end rows are the tables' ends (level 1 at the outer ends, level 0 at the thresholds).
    for (int r = 0; r < b.positiveRows; ++r)
        b.rows.push_back(lutColour(s.posLut, 1.0f - static_cast<float>(r) / static_cast<float>(b.positiveRows - 1)));
    for (int r = 0; r < b.neutralRows; ++r) b.rows.push_back(kNeutral);
    for (int r = 0; r < b.negativeRows; ++r)
        b.rows.push_back(lutColour(s.negLut, static_cast<float>(r) / static_cast<float>(b.negativeRows - 1)));
    const float top = b.rect.y;
    const auto rowCentre = [&](int r) { return top + static_cast<float>(r) + 0.5f; };
    b.ticks = {{2 * b.thrPos, rowCentre(0), ">=" + number(2 * b.thrPos)},
               {b.thrPos, rowCentre(b.positiveRows - 1), number(b.thrPos)},
               {-b.thrNeg, rowCentre(b.positiveRows + b.neutralRows), number(-b.thrNeg)},
               {-2 * b.thrNeg, rowCentre(total - 1), "<=" + number(-2 * b.thrNeg)}};
    return b;
}

// The width the bar, its ticks and their labels take from the right edge.
float barStripWidth(const ColourBarLayout& b, const AnnotationMetrics& m) {
    float label = 0;
    for (const BarTick& t : b.ticks) label = std::max(label, textWidth(t.label, m.fontSize));
    return m.margin + m.barWidth + m.tickLength + 0.3f * m.fontSize + label + m.margin;
}

// A legend's clauses, each to start a line of its own: split after each ", " outside parentheses
// ("|t|>3.10 p<0.0025 df113," "cluster p<0.05 (>=23 vox, 1000 perm)," "AR(1)").
std::vector<std::string> clauses(const std::string& text) {
    std::vector<std::string> out(1);
    int depth = 0;
    for (size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        depth += c == '(' ? 1 : c == ')' && depth > 0 ? -1 : 0;
        out.back() += c;
        if (c == ',' && depth == 0 && i + 1 < text.size() && text[i + 1] == ' ') out.emplace_back();
    }
    return out;
}

// The inference legend's lines in the bottom-right corner of a picture `height` pixels high, below
// the bar's lowest tick label and `top` (the time stamp's bottom): wrapped to the narrowest width
// from `minWidth` (always tried) up to `maxWidth`, a character at a time, at which they fit,
// each clause from a new line.
void placeInference(ColourBarLayout& b, const AnnotationMetrics& m, float height, float top, float minWidth, float maxWidth) {
    b.inference.clear();
    b.inferenceRect = {};
    b.inferenceSize = m.inferenceSize;
    if (!b.shown || b.inferenceLegend.empty()) return;
    const float size = m.inferenceSize, lineStep = 1.25f * size;
    // The lowest tick's label is centred on the bar's last row.
    const float upper = std::max(b.rect.y + b.rect.h + 0.5f * m.fontSize, top) + 0.25f * size;
    const float lower = height - m.margin;
    if (lower - upper < size) return;
    const size_t fit = 1 + static_cast<size_t>(std::floor((lower - upper - size) / lineStep));
    const float right = b.rect.x + b.rect.w;
    for (float w = minWidth;; w += textWidth("x", size)) {
        std::vector<std::string> lines;
        for (const std::string& clause : clauses(b.inferenceLegend)) {
            const std::vector<std::string> wrapped = wrapWords(clause, w, size);
            lines.insert(lines.end(), wrapped.begin(), wrapped.end());
        }
        if (lines.empty()) return;  // a legend of spaces
        if (lines.size() <= fit) {
            float widest = 0;
            for (const std::string& line : lines) widest = std::max(widest, textWidth(line, size));
            const float h = static_cast<float>(lines.size() - 1) * lineStep + size;
            b.inferenceRect = {right - widest, lower - h, widest, h};
            b.inference = std::move(lines);
            return;
        }
        if (w >= maxWidth) return;
    }
}

TimeStampLayout timeStamp(const BcvFile& file, const RenderSettings& s) {
    TimeStampLayout t;
    t.shown = file.timesteps() > 0;
    if (!t.shown) return t;
    const double tr = file.trSeconds();
    t.step = s.time;
    t.lastStep = file.timesteps() - 1;
    t.seconds = static_cast<double>(s.time) * tr;
    t.lines.push_back("t = " + seconds(t.seconds, tr) + " s   step " + toString(t.step) + "/" + toString(t.lastStep));
    const Json* act = file.metadata().find("activity");
    t.hasEvents = act && act->isObject() && act->find("events");
    if (t.hasEvents) {
        t.conditions = activeConditions(fileEvents(file), t.seconds, tr);
        std::string line;
        for (const std::string& c : t.conditions) line += (line.empty() ? "" : " + ") + c;
        t.lines.push_back(line.empty() ? "rest" : asciiText(line));
    }
    const StepMotion motion = stepMotion(file, t.step);
    t.censored = motion.censored;
    t.framewiseDisplacement = motion.framewiseDisplacement;
    if (t.censored) {
        char fd[48];
        std::snprintf(fd, sizeof fd, " (FD %.1f mm)", t.framewiseDisplacement);
        t.lines.push_back(std::string("censored") + (t.framewiseDisplacement >= 0 ? fd : ""));
    }
    return t;
}

// The chart from the left margin to `right`, standing on the bottom margin; none where its
// labels would not fit side by side or it would reach up to `top` (the time stamp's bottom).
MotionStripLayout motionStrip(const BcvFile& file, const RenderSettings& s, const AnnotationMetrics& m, float right, float top) {
    MotionStripLayout ms;
    const int64_t n = file.timesteps();
    if (n <= 0) return ms;
    const FileMotion f = fileMotion(file);
    if (!f.hasMotion || (f.framewiseDisplacement.empty() && !f.hasParameters)) return ms;
    const std::vector<double> fd = stepDisplacements(file, f);
    ms.scaleMm = f.hasFdCensor ? f.fdCensorMm : 0.0;
    for (const double v : fd)
        if (std::isfinite(v)) ms.scaleMm = std::max(ms.scaleMm, v);
    ms.scaleLabel = number(ms.scaleMm) + " mm";
    const float width = std::floor(right - m.margin);
    const float bottom = static_cast<float>(s.height) - m.margin;
    if (width < textWidth("FD 0.00 mm", m.fontSize) + textWidth(ms.scaleLabel, m.fontSize) + m.fontSize ||
        bottom - m.motionHeight - 1.5f * m.fontSize < top)
        return {};
    ms.shown = true;
    // Whole pixels a step; a run longer than the chart is wide takes a column for several steps.
    const float slot = std::floor(width / static_cast<float>(n));
    const int64_t columns = slot >= 1 ? n : static_cast<int64_t>(width);
    const float columnWidth = slot >= 1 ? slot : 1.0f;
    const float barWidth = columnWidth >= 3 ? columnWidth - 1 : columnWidth;
    ms.rect = {m.margin, bottom - m.motionHeight, columnWidth * static_cast<float>(columns), m.motionHeight};
    ms.step = s.time;
    for (int64_t c = 0; c < columns; ++c) {
        MotionBar b;
        b.firstStep = c * n / columns;
        b.lastStep = (c + 1) * n / columns - 1;
        b.framewiseDisplacement = std::numeric_limits<double>::quiet_NaN();
        for (int64_t t = b.firstStep; t <= b.lastStep; ++t) {
            const double v = fd[static_cast<size_t>(t)];
            if (std::isfinite(v) && (std::isnan(b.framewiseDisplacement) || v > b.framewiseDisplacement)) b.framewiseDisplacement = v;
            b.censored |= std::binary_search(f.censored.begin(), f.censored.end(), t);
        }
        const float x = ms.rect.x + columnWidth * static_cast<float>(c);
        const float h = std::isfinite(b.framewiseDisplacement) && ms.scaleMm > 0
                            ? m.motionHeight * static_cast<float>(b.framewiseDisplacement / ms.scaleMm)
                            : 0.0f;
        b.rect = {x, bottom - h, barWidth, h};
        if (ms.step >= b.firstStep && ms.step <= b.lastStep) ms.cursor = {x, ms.rect.y, columnWidth, ms.rect.h};
        ms.bars.push_back(b);
    }
    ms.hasCensorLine = f.hasFdCensor && ms.scaleMm > 0;
    if (ms.hasCensorLine)
        ms.censorY = std::max(ms.rect.y, std::floor(bottom - m.motionHeight * static_cast<float>(f.fdCensorMm / ms.scaleMm)));
    const bool known = ms.step >= 0 && ms.step < n && std::isfinite(fd[static_cast<size_t>(ms.step)]);
    ms.framewiseDisplacement = known ? fd[static_cast<size_t>(ms.step)] : -1;
    char label[48];
    std::snprintf(label, sizeof label, "FD %.2f mm", ms.framewiseDisplacement);
    ms.label = known ? label : "FD n/a";
    return ms;
}

// The top of the strip's labels: what the letters keep clear of.
float motionStripTop(const MotionStripLayout& ms, const AnnotationMetrics& m) { return ms.rect.y - 1.5f * m.fontSize; }

std::vector<OrientationLetter> letters(const BcvFile& file, const RenderSettings& s, float left, float top, float right,
                                       float bottom, float letterSize) {
    struct Candidate {
        char letter;
        double strength;  // the axis's length on screen
        float x, y, dx, dy;
    };
    std::vector<Candidate> found;
    const char names[3][2] = {{'R', 'L'}, {'A', 'P'}, {'S', 'I'}};
    const float cx = (left + right) / 2, cy = (top + bottom) / 2;
    const float inset = 0.6f * letterSize;
    const float hx = std::max(0.0f, (right - left) / 2 - inset), hy = std::max(0.0f, (bottom - top) / 2 - inset);
    const double minLength = std::sin(kAlongViewDegrees * 3.14159265358979323846 / 180.0);
    for (int a = 0; a < 3; ++a) {
        Vec3 axis{0, 0, 0};
        axis[static_cast<size_t>(a)] = 1.0;
        const std::array<double, 2> d = screenDirection(file, s, axis);
        const double len = std::hypot(d[0], d[1]);
        if (len < minLength) continue;
        const float dx = static_cast<float>(d[0] / len), dy = static_cast<float>(d[1] / len);
        // From the centre along the direction to the first edge of the inset frame.
        const float tx = std::fabs(dx) > 1e-6f ? hx / std::fabs(dx) : 1e30f, ty = std::fabs(dy) > 1e-6f ? hy / std::fabs(dy) : 1e30f;
        const float t = std::min(tx, ty);
        found.push_back({names[a][0], len, cx + t * dx, cy + t * dy, dx, dy});
        found.push_back({names[a][1], len, cx - t * dx, cy - t * dy, -dx, -dy});
    }
    // The strongest axes first; a letter that lands on another's label joins it.
    std::stable_sort(found.begin(), found.end(), [](const Candidate& p, const Candidate& q) { return p.strength > q.strength; });
    std::vector<OrientationLetter> out;
    for (const Candidate& c : found) {
        auto near = std::find_if(out.begin(), out.end(),
                                 [&](const OrientationLetter& o) { return std::hypot(o.x - c.x, o.y - c.y) < 1.5f * letterSize; });
        if (near != out.end())
            near->text += c.letter;
        else
            out.push_back({std::string(1, c.letter), c.x, c.y, c.dx, c.dy});
    }
    // A label of two or three letters is wider than the one its place was found for.
    for (OrientationLetter& o : out) {
        const float half = textWidth(o.text, letterSize) / 2;
        if (right - left > 2 * half) o.x = std::clamp(o.x, left + half, right - half);
    }
    return out;
}

void addPrimitives(AnnotationLayout& l, const AnnotationMetrics& m) {
    const ColourBarLayout& b = l.bar;
    if (b.shown) {
        const PixelRect& r = b.rect;
        // The frame one pixel outside the coloured column, so that the end rows stay the tables' colours.
        l.fills.push_back({{r.x - 1, r.y - 1, r.w + 2, 1}, kFrame});
        l.fills.push_back({{r.x - 1, r.y + r.h, r.w + 2, 1}, kFrame});
        l.fills.push_back({{r.x - 1, r.y, 1, r.h}, kFrame});
        l.fills.push_back({{r.x + r.w, r.y, 1, r.h}, kFrame});
        for (size_t i = 0; i < b.rows.size(); ++i) l.fills.push_back({{r.x, r.y + static_cast<float>(i), r.w, 1}, b.rows[i]});
        for (const BarTick& t : b.ticks) {
            l.fills.push_back({{r.x - 1 - m.tickLength, std::floor(t.y), m.tickLength, 1}, kFrame});
            AnnotationText label;
            label.text = t.label;
            label.x = r.x - 1 - m.tickLength - 0.3f * m.fontSize;
            label.y = t.y;
            label.size = m.fontSize;
            label.alignX = AlignX::Right;
            label.alignY = AlignY::Centre;
            l.texts.push_back(label);
        }
        AnnotationText units;
        units.text = b.units;
        units.x = r.x + r.w;
        units.y = r.y - 1 - 0.4f * m.fontSize;
        units.size = m.fontSize;
        units.alignX = AlignX::Right;
        units.alignY = AlignY::Bottom;
        if (!units.text.empty()) l.texts.push_back(units);
        for (size_t i = 0; i < b.inference.size(); ++i) {
            AnnotationText line;
            line.text = b.inference[i];
            line.x = b.inferenceRect.x + b.inferenceRect.w;
            line.y = b.inferenceRect.y + static_cast<float>(i) * 1.25f * b.inferenceSize;
            line.size = b.inferenceSize;
            line.alignX = AlignX::Right;
            l.texts.push_back(line);
        }
    }
    for (size_t i = 0; i < l.time.lines.size(); ++i) {
        AnnotationText line;
        line.text = l.time.lines[i];
        line.x = m.margin;
        line.y = m.margin + static_cast<float>(i) * 1.25f * m.fontSize;
        line.size = m.fontSize;
        l.texts.push_back(line);
    }
    for (const OrientationLetter& o : l.letters) {
        AnnotationText letter;
        letter.text = o.text;
        letter.x = o.x;
        letter.y = o.y;
        letter.size = std::round(1.3f * m.fontSize);
        letter.alignX = AlignX::Centre;
        letter.alignY = AlignY::Centre;
        letter.colour = {255, 255, 96, 255};
        l.texts.push_back(letter);
    }
    const MotionStripLayout& ms = l.motion;
    if (ms.shown) {
        const PixelRect& r = ms.rect;
        l.fills.push_back({{r.x - 1, r.y - 1, r.w + 2, r.h + 2}, kMotionBack});
        if (ms.cursor.w > 0) l.fills.push_back({ms.cursor, kMotionCursor});
        for (const MotionBar& mb : ms.bars)
            if (mb.rect.h > 0) l.fills.push_back({mb.rect, mb.censored ? kMotionCensored : kMotionBar});
        if (ms.hasCensorLine) l.fills.push_back({{r.x, ms.censorY, r.w, 1}, kMotionCensorLine});
        for (const bool left : {true, false}) {
            AnnotationText t;
            t.text = left ? ms.label : ms.scaleLabel;
            t.x = left ? r.x : r.x + r.w;
            t.y = r.y - 1 - 0.25f * m.fontSize;
            t.size = m.fontSize;
            t.alignX = left ? AlignX::Left : AlignX::Right;
            t.alignY = AlignY::Bottom;
            l.texts.push_back(t);
        }
    }
}

}  // namespace

AnnotationMetrics annotationMetrics(int width, int height) {
    const float side = static_cast<float>(std::min(width, height));
    AnnotationMetrics m;
    m.fontSize = std::clamp(std::round(side * 0.035f), 10.0f, 48.0f);
    m.margin = std::max(4.0f, std::round(side * 0.02f));
    m.barWidth = std::max(6.0f, std::round(side * 0.03f));
    m.barHeight = std::max(12.0f, std::round(static_cast<float>(height) * 0.45f));
    m.tickLength = std::max(3.0f, std::round(m.barWidth * 0.4f));
    m.motionHeight = std::max(8.0f, std::round(static_cast<float>(height) * 0.08f));
    m.inferenceSize = std::max(9.0f, std::round(0.8f * m.fontSize));
    return m;
}

std::string unitsLabel(const std::string& units) {
    if (units == "z") return "z";
    if (units == "psc") return "% signal change";
    if (units == "diff") return "difference";
    return units;
}

std::string asciiText(const std::string& utf8) {
    // The signs a statistics legend or a unit is likely to use, spelt in ASCII.
    static const std::pair<uint32_t, const char*> kSpelt[] = {
        {0x00A0, " "},   {0x00B1, "+/-"}, {0x00B2, "2"},   {0x00B3, "3"},    {0x00B5, "u"},   {0x00B7, "."},
        {0x00D7, "x"},   {0x00F7, "/"},   {0x03B1, "alpha"}, {0x03B2, "beta"}, {0x03C1, "rho"}, {0x03BC, "u"},
        {0x03C3, "sigma"}, {0x03C7, "chi"}, {0x2010, "-"}, {0x2011, "-"},   {0x2012, "-"},   {0x2013, "-"},
        {0x2014, "-"},   {0x2018, "'"},   {0x2019, "'"},   {0x201C, "\""},  {0x201D, "\""},  {0x2026, "..."},
        {0x2212, "-"},   {0x2248, "~"},   {0x2260, "!="},  {0x2264, "<="},  {0x2265, ">="}};
    std::string out;
    for (size_t i = 0; i < utf8.size();) {
        const auto c = static_cast<unsigned char>(utf8[i]);
        if (c < 0x80) {
            out += c < 0x20 || c == 0x7F ? ' ' : static_cast<char>(c);
            ++i;
            continue;
        }
        // A well-formed sequence of 2 to 4 bytes, or one stray byte.
        const size_t n = c >= 0xF0 && c < 0xF5 ? 4 : c >= 0xE0 ? 3 : c >= 0xC2 && c < 0xE0 ? 2 : 1;
        uint32_t cp = n == 4 ? c & 0x07u : n == 3 ? c & 0x0Fu : c & 0x1Fu;
        bool ok = n > 1 && i + n <= utf8.size();
        for (size_t k = 1; ok && k < n; ++k) {
            const auto b = static_cast<unsigned char>(utf8[i + k]);
            ok = (b & 0xC0) == 0x80;
            cp = (cp << 6) | (b & 0x3Fu);
        }
        if (!ok) {
            out += '?';
            ++i;
            continue;
        }
        const auto spelt = std::find_if(std::begin(kSpelt), std::end(kSpelt), [&](const auto& e) { return e.first == cp; });
        out += spelt != std::end(kSpelt) ? spelt->second : "?";
        i += n;
    }
    return out;
}

FileInference fileInference(const BcvFile& file) {
    FileInference f;
    const Json* act = file.metadata().find("activity");
    const Json* inf = act && act->isObject() ? act->find("inference") : nullptr;
    if (!inf || inf->isNull()) return f;
    const std::string& path = file.path();
    if (!inf->isObject()) throw FormatError(path, "metadata activity.inference", inf->dump(), "must be an object");
    f.present = true;
    const auto field = [](const char* key) { return std::string("metadata activity.inference.") + key; };
    const auto text = [&](const char* key) {
        const Json* v = inf->find(key);
        if (!v || v->isNull()) return std::string();
        if (!v->isString()) throw FormatError(path, field(key), v->dump(), "must be a string or null");
        return v->asString();
    };
    // A number or null, within [lo, hi].
    const auto value = [&](const char* key, double lo, double hi, const char* what) {
        const Json* v = inf->find(key);
        if (!v || v->isNull()) return FileInference::kNone;
        if (!v->isNumber() || !(v->asNumber() >= lo && v->asNumber() <= hi))
            throw FormatError(path, field(key), v->dump(), std::string("must be ") + what + " or null");
        return v->asNumber();
    };
    const double kAny = std::numeric_limits<double>::infinity();
    f.method = text("method");
    f.statistic = text("statistic");
    f.prewhitening = text("prewhitening");
    f.legend = text("legend");
    f.df = value("df", 0, kAny, "a number of degrees of freedom (>= 0)");
    f.effectiveSamples = value("effective_samples", 0, kAny, "a number of samples (>= 0)");
    f.cut = value("cut", 0, kAny, "the statistic's cut (>= 0)");
    f.p = value("p", 0, 1, "a probability (0 to 1)");
    f.q = value("q", 0, 1, "a false discovery rate (0 to 1)");
    f.clusterP = value("cluster_p", 0, 1, "a probability (0 to 1)");
    f.clusterMinVoxels = value("cluster_min_voxels", 0, kAny, "a number of voxels (>= 0)");
    f.permutations = value("permutations", 0, kAny, "a number of permutations (>= 0)");
    return f;
}

std::string inferenceLegend(const FileInference& f) {
    if (!f.present) return "";
    if (!f.legend.empty()) return f.legend;
    std::vector<std::string> parts;
    // The cut and its voxelwise p, then the map's correction, then the noise model.
    std::string cut;
    if (!std::isnan(f.cut)) {
        char fixed[48];
        std::snprintf(fixed, sizeof fixed, "%.2f", f.cut);
        cut = f.statistic == "chi2" || f.method == "power" ? "power>" + number(f.cut) : std::string("|t|>") + fixed;
    }
    const auto add = [&](const std::string& piece) { cut += (cut.empty() ? "" : " ") + piece; };
    if (!std::isnan(f.p)) add("p<" + number(f.p));
    if (!std::isnan(f.df)) add("df" + count(f.df));
    if (!std::isnan(f.effectiveSamples)) add("n_eff " + number(f.effectiveSamples));
    if (!cut.empty()) parts.push_back(cut);
    if (f.method == "fdr") parts.push_back(std::isnan(f.q) ? "FDR" : "FDR q<" + number(f.q));
    if (f.method == "cluster") {
        std::string c = "cluster";
        if (!std::isnan(f.clusterP)) c += " p<" + number(f.clusterP);
        std::string extent;
        if (!std::isnan(f.clusterMinVoxels)) extent = ">=" + count(f.clusterMinVoxels) + " vox";
        if (!std::isnan(f.permutations)) extent += (extent.empty() ? "" : ", ") + count(f.permutations) + " perm";
        if (!extent.empty()) c += " (" + extent + ")";
        parts.push_back(c);
    } else if (!std::isnan(f.clusterMinVoxels) && f.clusterMinVoxels > 1) {
        // --min-cluster's cleanup of the voxelwise map.
        parts.push_back("clusters >=" + count(f.clusterMinVoxels) + " vox");
    }
    // "none", or design-free's "none (brain AR(1) noise model)": nothing was whitened.
    if (!f.prewhitening.empty() && f.prewhitening.rfind("none", 0) != 0) parts.push_back(f.prewhitening);
    std::string out;
    for (const std::string& part : parts) out += (out.empty() ? "" : ", ") + part;
    return out;
}

std::vector<RunEvent> fileEvents(const BcvFile& file) {
    std::vector<RunEvent> out;
    const Json* act = file.metadata().find("activity");
    const Json* events = act && act->isObject() ? act->find("events") : nullptr;
    if (!events) return out;
    if (!events->isArray()) throw FormatError(file.path(), "metadata activity.events", "", "must be an array");
    for (size_t i = 0; i < events->size(); ++i) {
        const Json& e = (*events)[i];
        const std::string field = "metadata activity.events[" + toString(i) + "]";
        const Json* onset = e.isObject() ? e.find("onset") : nullptr;
        const Json* duration = e.isObject() ? e.find("duration") : nullptr;
        const Json* type = e.isObject() ? e.find("trial_type") : nullptr;
        if (!onset || !onset->isNumber() || !duration || !duration->isNumber() || !(duration->asNumber() >= 0))
            throw FormatError(file.path(), field, e.dump(), "needs a numeric onset and a duration >= 0 (seconds)");
        if (type && !type->isString() && !type->isNull()) throw FormatError(file.path(), field + ".trial_type", type->dump(), "must be a string");
        out.push_back({onset->asNumber(), duration->asNumber(), type && type->isString() ? type->asString() : ""});
    }
    return out;
}

FileMotion fileMotion(const BcvFile& file) {
    FileMotion m;
    const std::string& path = file.path();
    const Json& meta = file.metadata();
    const Json* act = meta.find("activity");
    const Json* censored = act && act->isObject() ? act->find("censored") : nullptr;
    if (censored && !censored->isNull()) {
        if (!censored->isArray()) throw FormatError(path, "metadata activity.censored", censored->dump(), "must be an array of step indices");
        for (size_t i = 0; i < censored->size(); ++i) {
            const Json& v = (*censored)[i];
            const std::string field = "metadata activity.censored[" + toString(i) + "]";
            if (!v.isNumber() || v.asNumber() < 0 || v.asNumber() != std::floor(v.asNumber()))
                throw FormatError(path, field, v.dump(), "must be a step index (a whole number >= 0)");
            if (v.asNumber() >= static_cast<double>(file.timesteps()))
                throw FormatError(path, field, v.dump(), "lies outside the run's steps 0.." + toString(file.timesteps() - 1));
            m.censored.push_back(v.asInt());
        }
        std::sort(m.censored.begin(), m.censored.end());
        m.censored.erase(std::unique(m.censored.begin(), m.censored.end()), m.censored.end());
    }
    const Json* motion = meta.find("motion");
    if (!motion || motion->isNull()) return m;
    if (!motion->isObject()) throw FormatError(path, "metadata motion", motion->dump(), "must be an object");
    m.hasMotion = true;
    if (const Json* fd = motion->find("framewise_displacement"); fd && !fd->isNull()) {
        if (!fd->isArray()) throw FormatError(path, "metadata motion.framewise_displacement", fd->dump(), "must be an array (mm, one a step)");
        for (size_t i = 0; i < fd->size(); ++i) {
            const Json& v = (*fd)[i];
            // null is n/a (fMRIPrep's first volume).
            if (!v.isNull() && (!v.isNumber() || !(v.asNumber() >= 0)))
                throw FormatError(path, "metadata motion.framewise_displacement[" + toString(i) + "]", v.dump(),
                                  "must be a number of mm >= 0, or null for n/a");
            m.framewiseDisplacement.push_back(v.isNumber() ? v.asNumber() : std::numeric_limits<double>::quiet_NaN());
        }
    }
    if (const Json* c = motion->find("fd_censor_mm"); c && !c->isNull()) {
        if (!c->isNumber() || !(c->asNumber() > 0))
            throw FormatError(path, "metadata motion.fd_censor_mm", c->dump(), "must be a distance in mm (> 0) or null");
        m.hasFdCensor = true;
        m.fdCensorMm = c->asNumber();
    }
    if (const Json* cols = motion->find("confound_columns"); cols && !cols->isNull()) {
        if (!cols->isArray()) throw FormatError(path, "metadata motion.confound_columns", cols->dump(), "must be an array of names");
        for (const Json& n : cols->items()) {
            if (!n.isString()) throw FormatError(path, "metadata motion.confound_columns", n.dump(), "must be a column name");
            m.confoundColumns.push_back(n.asString());
        }
    }
    if (const Json* params = motion->find("parameters"); params && !params->isNull()) {
        if (!params->isObject())
            throw FormatError(path, "metadata motion.parameters", params->dump(), "must be an object of the six motion parameters");
        for (size_t p = 0; p < kMotionParameterNames.size(); ++p) {
            const std::string field = std::string("metadata motion.parameters.") + kMotionParameterNames[p];
            const char* unit = p < 3 ? "mm" : "radians";
            const Json* values = params->find(kMotionParameterNames[p]);
            if (!values || !values->isArray())
                throw FormatError(path, field, values ? values->dump() : "missing", std::string("must be an array (") + unit + ", one a step)");
            if (static_cast<int64_t>(values->size()) != file.timesteps())
                throw FormatError(path, field, toString(values->size()) + " values",
                                  "must have one value per step (" + toString(file.timesteps()) + ")");
            for (size_t i = 0; i < values->size(); ++i) {
                const Json& v = (*values)[i];
                if (!v.isNumber() || !std::isfinite(v.asNumber()))
                    throw FormatError(path, field + "[" + toString(i) + "]", v.dump(), std::string("must be a finite number of ") + unit);
                m.parameters[p].push_back(v.asNumber());
            }
        }
        m.hasParameters = true;
    }
    if (const Json* source = motion->find("source"); source && !source->isNull()) {
        if (!source->isString())
            throw FormatError(path, "metadata motion.source", source->dump(), "must be a string (\"realignment\" or \"confounds\")");
        m.source = source->asString();
    }
    return m;
}

StepMotion stepMotion(const BcvFile& file, int64_t step) {
    const FileMotion f = fileMotion(file);
    StepMotion m;
    m.censored = std::binary_search(f.censored.begin(), f.censored.end(), step);
    if (step >= 0 && static_cast<size_t>(step) < f.framewiseDisplacement.size() &&
        std::isfinite(f.framewiseDisplacement[static_cast<size_t>(step)]))
        m.framewiseDisplacement = f.framewiseDisplacement[static_cast<size_t>(step)];
    return m;
}

std::vector<std::string> activeConditions(const std::vector<RunEvent>& events, double t, double tr) {
    std::vector<std::string> out;
    for (const RunEvent& e : events) {
        // A zero-duration event is active in the volume that holds its onset.
        const bool overlaps = e.duration > 0 ? (e.onset < t + tr && t < e.onset + e.duration) : (e.onset >= t && e.onset < t + tr);
        const std::string name = e.trialType.empty() ? "task" : e.trialType;
        if (overlaps && std::find(out.begin(), out.end(), name) == out.end()) out.push_back(name);
    }
    return out;
}

std::array<double, 2> screenDirection(const BcvFile& file, const RenderSettings& s, const Vec3& world) {
    // The renderer's image axes (index space) back in the world: indexToWorld's linear part
    // times du and dv, the world's right and up across half the view.
    const ViewRays v = viewRays(file, s);
    const Mat4& m = file.brickSpace().indexToWorld;
    const auto toWorld = [&](const glm::vec3& d) {
        Vec3 w{};
        for (size_t r = 0; r < 3; ++r) w[r] = m[r][0] * d.x + m[r][1] * d.y + m[r][2] * d.z;
        return w;
    };
    const Vec3 right = toWorld(v.du), up = toWorld(v.dv);
    const auto dot = [](const Vec3& a, const Vec3& b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; };
    const double rl = std::sqrt(dot(right, right)), ul = std::sqrt(dot(up, up));
    // Pixels run down the image, the view's up vector up it.
    return {dot(world, right) / rl, -dot(world, up) / ul};
}

AnnotationLayout annotationLayout(const BcvFile& file, const RenderSettings& s, const AnnotationParts& parts) {
    AnnotationLayout l;
    const AnnotationMetrics m = annotationMetrics(s.width, s.height);
    if (parts.colourBar) l.bar = colourBar(file, s, m);
    if (parts.timeStamp) l.time = timeStamp(file, s);
    const float right = static_cast<float>(s.width) - (l.bar.shown ? barStripWidth(l.bar, m) : m.margin);
    // The time stamp's bottom: the letters and the motion strip keep below it.
    const float top = m.margin + static_cast<float>(l.time.lines.size()) * 1.25f * m.fontSize;
    // The inference legend: in the bar's strip (inside its margins) where it fits, else as wide as it needs.
    if (l.bar.shown)
        placeInference(l.bar, m, static_cast<float>(s.height), top, l.bar.rect.x + l.bar.rect.w - (right + m.margin),
                       static_cast<float>(s.width) - 2 * m.margin);
    const PixelRect& legend = l.bar.inferenceRect;
    const bool hasLegend = !l.bar.inference.empty();
    // The motion strip ends a margin left of the legend's lines.
    if (parts.motion) l.motion = motionStrip(file, s, m, hasLegend ? std::min(right, legend.x - m.margin) : right, top);
    if (parts.orientation) {
        // The letters keep clear of the time stamp above, the bar's strip on the right and the motion strip below.
        const float bottom = l.motion.shown ? motionStripTop(l.motion, m) : static_cast<float>(s.height) - m.margin;
        const float letterSize = std::round(1.3f * m.fontSize);
        l.letters = letters(file, s, m.margin, top, right, bottom, letterSize);
        // and above a legend wider than the strip, where one would land on its lines.
        const auto onLegend = [&](const OrientationLetter& o) {
            const float half = textWidth(o.text, letterSize) / 2;
            return o.x + half > legend.x && o.x - half < legend.x + legend.w && o.y + letterSize / 2 > legend.y &&
                   o.y - letterSize / 2 < legend.y + legend.h;
        };
        if (hasLegend && std::any_of(l.letters.begin(), l.letters.end(), onLegend))
            l.letters = letters(file, s, m.margin, top, right, std::min(bottom, legend.y - 0.25f * m.fontSize), letterSize);
    }
    addPrimitives(l, m);
    return l;
}

SheetLayout contactSheetLayout(const BcvFile& file, const std::vector<RenderSettings>& tiles, int cols, bool lettersPerTile) {
    if (tiles.empty() || cols < 1) throw Error("contactSheetLayout: needs at least one tile and one column");
    const int tw = tiles[0].width, th = tiles[0].height;
    const int rows = (static_cast<int>(tiles.size()) + cols - 1) / cols;
    const int gridW = tw * cols, gridH = th * rows;
    const AnnotationMetrics m = annotationMetrics(gridW, gridH);
    const float letterSize = std::round(1.3f * m.fontSize);
    const int pad = static_cast<int>(std::ceil(lettersPerTile ? m.margin : 1.6f * letterSize));
    RenderSettings whole = tiles[0];
    whole.width = gridW;
    whole.height = gridH + 2 * pad;
    ColourBarLayout probe = colourBar(file, whole, m);
    // The bar's strip beyond the letters' band on the right, wider where the inference legend needs it.
    int strip = probe.shown ? static_cast<int>(std::ceil(barStripWidth(probe, m))) : 0;
    const float legendMin = static_cast<float>(strip) - 2 * m.margin;
    const float legendMax = std::max(legendMin, static_cast<float>(gridW) / 2);
    placeInference(probe, m, static_cast<float>(whole.height), 0, legendMin, legendMax);
    if (!probe.inference.empty()) strip = std::max(strip, static_cast<int>(std::ceil(probe.inferenceRect.w + 2 * m.margin)));
    SheetLayout sheet;
    sheet.tilesX = sheet.tilesY = pad;
    sheet.width = 2 * pad + gridW + strip;
    sheet.height = gridH + 2 * pad;
    whole.width = sheet.width;
    whole.height = sheet.height;
    AnnotationLayout& l = sheet.layout;
    l.bar = probe.shown ? colourBar(file, whole, m) : probe;
    placeInference(l.bar, m, static_cast<float>(sheet.height), 0, legendMin, legendMax);
    if (!lettersPerTile)
        l.letters = letters(file, whole, 0, 0, static_cast<float>(2 * pad + gridW), static_cast<float>(sheet.height), letterSize);
    addPrimitives(l, m);
    for (size_t i = 0; i < tiles.size(); ++i) {
        AnnotationLayout tile = annotationLayout(file, tiles[i], {false, true, lettersPerTile, false});
        const int c = static_cast<int>(i) % cols, r = static_cast<int>(i) / cols;
        offsetLayout(tile, static_cast<float>(pad + c * tw), static_cast<float>(pad + r * th));
        appendLayout(l, tile);
    }
    return sheet;
}

void offsetLayout(AnnotationLayout& l, float dx, float dy) {
    l.bar.rect.x += dx;
    l.bar.rect.y += dy;
    for (BarTick& t : l.bar.ticks) t.y += dy;
    for (OrientationLetter& o : l.letters) {
        o.x += dx;
        o.y += dy;
    }
    const auto move = [&](PixelRect& r) {
        r.x += dx;
        r.y += dy;
    };
    move(l.bar.inferenceRect);
    move(l.motion.rect);
    move(l.motion.cursor);
    for (MotionBar& b : l.motion.bars) move(b.rect);
    l.motion.censorY += dy;
    for (AnnotationFill& f : l.fills) {
        f.rect.x += dx;
        f.rect.y += dy;
    }
    for (AnnotationText& t : l.texts) {
        t.x += dx;
        t.y += dy;
    }
}

void appendLayout(AnnotationLayout& into, const AnnotationLayout& from) {
    if (from.bar.shown) into.bar = from.bar;
    if (from.time.shown) into.time = from.time;
    if (from.motion.shown) into.motion = from.motion;
    into.letters.insert(into.letters.end(), from.letters.begin(), from.letters.end());
    into.fills.insert(into.fills.end(), from.fills.begin(), from.fills.end());
    into.texts.insert(into.texts.end(), from.texts.begin(), from.texts.end());
}

}  // namespace boldcast
