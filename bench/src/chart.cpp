#include "chart.h"

#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "boldcast/error.h"
#include "chart_font.h"

namespace boldcast::bench {

namespace {

constexpr int kWidth = 1000, kHeight = 560;
constexpr int kPlotLeft = 90, kPlotRight = 970, kPlotTop = 100, kPlotBottom = 470;
constexpr int kBarGap = 8, kMaxBarWidth = 80;

struct Rgb {
    uint8_t r, g, b;
};
constexpr Rgb kSkipOnColour{31, 119, 180};
constexpr Rgb kSkipOffColour{255, 127, 14};
constexpr Rgb kInk{20, 20, 20};
constexpr Rgb kMuted{90, 90, 90};
constexpr Rgb kGrid{222, 222, 222};
constexpr Rgb kAxis{60, 60, 60};

enum class Align { Left, Center, Right };

// An RGB8 image drawn by direct pixel writes (boxes: exact colours) and by
// OpenImageIO's text renderer, which works on the same pixels through a wrapping ImageBuf.
class Canvas {
public:
    Canvas(int width, int height)
        : width_(width), height_(height),
          pixels_(static_cast<size_t>(width) * static_cast<size_t>(height) * 3, uint8_t{255}),
          image_(OIIO::ImageSpec(width, height, 3, OIIO::TypeDesc::UINT8), pixels_.data()) {
        const char* env = std::getenv("BOLDCAST_CHART_FONT");
        font_ = env && *env ? env : "DejaVuSans";
        trueType_ = OIIO::ImageBufAlgo::text_size("0", 12, font_).defined();
    }
    Canvas(const Canvas&) = delete;
    Canvas& operator=(const Canvas&) = delete;

    // Fills [x0, x1) × [y0, y1), clipped to the image.
    void box(int x0, int y0, int x1, int y1, Rgb c) {
        x0 = std::max(x0, 0), y0 = std::max(y0, 0);
        x1 = std::min(x1, width_), y1 = std::min(y1, height_);
        for (int y = y0; y < y1; ++y) {
            const size_t row = static_cast<size_t>(y) * static_cast<size_t>(width_);
            uint8_t* p = pixels_.data() + (row + static_cast<size_t>(x0)) * 3;
            for (int x = x0; x < x1; ++x, p += 3) p[0] = c.r, p[1] = c.g, p[2] = c.b;
        }
    }

    // Text with its baseline on row `baseline`, anchored at x by `align`. With
    // maxWidth > 0 it is shrunk (to two thirds of `size` at most), then cut short
    // with "...", to fit.
    void text(int x, int baseline, const std::string& s, int size, Rgb c, Align align, int maxWidth = 0) {
        if (s.empty()) return;
        const int requestedSize = size;
        std::string shown = s;
        if (maxWidth > 0) {
            const int smallest = std::max(8, size * 2 / 3);
            while (size > smallest && textWidth(shown, size) > maxWidth) --size;
            if (textWidth(shown, size) > maxWidth) shown = cutToWidth(shown, size, maxWidth);
        }
        if (trueType_) {
            const std::array<float, 3> colour{c.r / 255.0f, c.g / 255.0f, c.b / 255.0f};
            const auto alignX = align == Align::Left     ? OIIO::ImageBufAlgo::TextAlignX::Left
                                : align == Align::Center ? OIIO::ImageBufAlgo::TextAlignX::Center
                                                         : OIIO::ImageBufAlgo::TextAlignX::Right;
            if (OIIO::ImageBufAlgo::render_text(image_, x, baseline, shown, size, font_,
                                                OIIO::cspan<float>(colour.data(), 3), alignX,
                                                OIIO::ImageBufAlgo::TextAlignY::Baseline))
                return;
            // The font loaded for measuring but not for drawing: the bitmap font
            // takes over for the rest of the chart, so its labels look alike.
            image_.geterror();
            trueType_ = false;
            text(x, baseline, s, requestedSize, c, align, maxWidth);
            return;
        }
        bitmapText(x, baseline, shown, size, c, align);
    }

    void writePng(const std::string& path, const std::string& reportedPath) const {
        if (!image_.write(path, OIIO::TypeDesc::UINT8, "png"))
            throw IoError(reportedPath, "cannot write the chart: " + image_.geterror());
    }

    // Width in pixels of `s` as text() would draw it at `size`, before fitting.
    int textWidth(const std::string& s, int size) const {
        if (trueType_) {
            const OIIO::ROI extent = OIIO::ImageBufAlgo::text_size(s, size, font_);
            if (extent.defined()) return extent.width();
        }
        const int scale = bitmapScale(size);
        const auto n = static_cast<int>(decodeUtf8(s).size());
        return n > 0 ? n * kGlyphAdvance * scale - scale : 0;
    }

private:
    // The bitmap font's scale for a TrueType size: glyphs about as tall as capitals.
    static int bitmapScale(int size) { return size >= 19 ? 3 : size >= 12 ? 2 : 1; }

    std::string cutToWidth(const std::string& s, int size, int maxWidth) const {
        const std::vector<CodePoint> chars = decodeUtf8(s);
        for (size_t keep = chars.size(); keep-- > 0;) {
            std::string candidate;
            for (size_t i = 0; i < keep; ++i) candidate += chars[i].bytes;
            candidate += "...";
            if (textWidth(candidate, size) <= maxWidth) return candidate;
        }
        return "...";
    }

    void bitmapText(int x, int baseline, const std::string& s, int size, Rgb c, Align align) {
        const int scale = bitmapScale(size);
        const int width = textWidth(s, size);
        int left = align == Align::Left ? x : align == Align::Center ? x - width / 2 : x - width;
        const int top = baseline - kGlyphHeight * scale;
        for (const CodePoint& cp : decodeUtf8(s)) {
            const GlyphRows& rows = glyphFor(cp.value);
            for (int r = 0; r < kGlyphHeight; ++r)
                for (int col = 0; col < kGlyphWidth; ++col)
                    if (rows[static_cast<size_t>(r)] & (1u << (kGlyphWidth - 1 - col)))
                        box(left + col * scale, top + r * scale, left + (col + 1) * scale, top + (r + 1) * scale, c);
            left += kGlyphAdvance * scale;
        }
    }

    int width_, height_;
    std::vector<uint8_t> pixels_;  // declared before image_, which wraps it
    OIIO::ImageBuf image_;
    std::string font_;
    bool trueType_ = false;
};

std::string fixed(double v, int decimals) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
    return buf;
}

// A y axis from 0 with a round step, about five gridlines, and room over the
// tallest bar for its label.
struct Axis {
    double top = 1, step = 0.2;
    int decimals = 1;
};

Axis niceAxis(double largest) {
    if (!std::isfinite(largest) || largest <= 0) largest = 1;
    const double target = largest * 1.08;
    const double raw = target / 5;
    const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
    const double normalised = raw / magnitude;
    const double stepInDecade = normalised <= 1     ? 1
                                : normalised <= 2   ? 2
                                : normalised <= 2.5 ? 2.5
                                : normalised <= 5   ? 5
                                                    : 10;
    Axis axis;
    axis.step = stepInDecade * magnitude;
    axis.top = std::ceil(target / axis.step) * axis.step;
    axis.decimals = 0;
    // Enough decimals that every tick (a multiple of the step) prints exactly.
    for (double scaled = axis.step; axis.decimals < 6 && std::fabs(scaled - std::round(scaled)) > 1e-6 * scaled;
         scaled *= 10)
        ++axis.decimals;
    return axis;
}

int barHeight(double value, const Axis& axis) {
    constexpr int plotHeight = kPlotBottom - kPlotTop;
    const long h = std::lround(std::max(0.0, value) / axis.top * plotHeight);
    return static_cast<int>(std::clamp(h, 0L, static_cast<long>(plotHeight)));
}

void drawLegend(Canvas& canvas) {
    constexpr int swatch = 14, baseline = 84, size = 13;
    const std::array<std::pair<const char*, Rgb>, 2> entries{
        {{"skip on", kSkipOnColour}, {"skip off", kSkipOffColour}}};
    // Right-aligned to the plot: entries laid out from the right edge leftwards.
    int right = kPlotRight;
    for (auto it = entries.rbegin(); it != entries.rend(); ++it) {
        canvas.text(right, baseline, it->first, size, kInk, Align::Right);
        const int swatchRight = right - canvas.textWidth(it->first, size) - 6;
        canvas.box(swatchRight - swatch, baseline - swatch + 2, swatchRight, baseline + 2, it->second);
        right = swatchRight - swatch - 24;
    }
}

void drawBar(Canvas& canvas, int x0, int x1, double value, const Axis& axis, Rgb colour, int decimals) {
    const int centre = (x0 + x1) / 2;
    if (!std::isfinite(value)) {
        canvas.text(centre, kPlotBottom - 6, "n/a", 12, kMuted, Align::Center);
        return;
    }
    const int h = barHeight(value, axis);
    canvas.box(x0, kPlotBottom - h, x1, kPlotBottom, colour);
    canvas.text(centre, kPlotBottom - h - 6, fixed(value, decimals), 13, kInk, Align::Center, x1 - x0 + kBarGap);
}

}  // namespace

void writeBarChartPng(const BarChart& chart, const std::string& path, const std::string& reportedPath) {
    Canvas canvas(kWidth, kHeight);
    canvas.text(kWidth / 2, 32, chart.title, 20, kInk, Align::Center, kWidth - 20);
    canvas.text(kWidth / 2, 56, chart.subtitle, 14, kMuted, Align::Center, kWidth - 20);
    canvas.text(kWidth - 10, kHeight - 10, chart.footer, 11, kMuted, Align::Right, kWidth - 20);
    canvas.text(10, 88, chart.unit, 13, kMuted, Align::Left, kPlotLeft + 200);
    drawLegend(canvas);

    double largest = 0;
    for (const BarGroup& g : chart.groups)
        for (const double v : {g.skipOn, g.skipOff})
            if (std::isfinite(v)) largest = std::max(largest, v);
    const Axis axis = niceAxis(largest);

    const auto ticks = static_cast<int>(std::lround(axis.top / axis.step));
    for (int k = 0; k <= ticks; ++k) {
        const double v = k * axis.step;
        const int y = kPlotBottom - barHeight(v, axis);
        canvas.box(kPlotLeft, y, kPlotRight, y + 1, kGrid);
        canvas.text(kPlotLeft - 8, y + 5, fixed(v, axis.decimals), 12, kMuted, Align::Right, kPlotLeft - 12);
    }

    if (chart.groups.empty())
        canvas.text((kPlotLeft + kPlotRight) / 2, (kPlotTop + kPlotBottom) / 2,
                    "no cells with early ray termination on", 16, kMuted, Align::Center);
    const auto n = static_cast<int>(chart.groups.size());
    const double groupWidth = n > 0 ? static_cast<double>(kPlotRight - kPlotLeft) / n : 0;
    const int barWidth = std::min(kMaxBarWidth, static_cast<int>(std::lround(0.3 * groupWidth)));
    for (int i = 0; i < n; ++i) {
        const BarGroup& g = chart.groups[static_cast<size_t>(i)];
        const auto centre = static_cast<int>(std::lround(kPlotLeft + (i + 0.5) * groupWidth));
        drawBar(canvas, centre - kBarGap / 2 - barWidth, centre - kBarGap / 2, g.skipOn, axis, kSkipOnColour,
                chart.valueDecimals);
        drawBar(canvas, centre + kBarGap / 2, centre + kBarGap / 2 + barWidth, g.skipOff, axis, kSkipOffColour,
                chart.valueDecimals);
        const auto labelWidth = static_cast<int>(groupWidth) - 6;
        canvas.text(centre, kPlotBottom + 24, g.label, 14, kInk, Align::Center, labelWidth);
        canvas.text(centre, kPlotBottom + 44, g.sublabel, 13, kMuted, Align::Center, labelWidth);
    }

    // Axes last, over the gridlines.
    canvas.box(kPlotLeft, kPlotTop, kPlotLeft + 1, kPlotBottom + 1, kAxis);
    canvas.box(kPlotLeft, kPlotBottom, kPlotRight, kPlotBottom + 1, kAxis);
    canvas.writePng(path, reportedPath);
}

}  // namespace boldcast::bench
