// Skip-versus-no-skip bar charts for `boldcast bench`, rendered with OpenImageIO.
//
// Layout (1000×560, 8-bit RGB, white background), fixed so a chart can be checked
// pixel by pixel: the plot area is x in [90, 970), y in [100, 470), the x axis on
// row 470. n groups share the plot width equally (w = 880 / n); a group centred on
// c has its skip-on bar over x in [c - 4 - b, c - 4) and its skip-off bar over
// [c + 4, c + 4 + b), b = min(80, round(0.3 w)), both standing on row 469 up to
// their value's height. Skip on is drawn in (31, 119, 180), skip off in (255, 127, 14).
#pragma once

#include <limits>
#include <string>
#include <vector>

namespace boldcast::bench {

// One (scene, backend) pair: its bars with skipping on and off. NaN: no such cell.
struct BarGroup {
    std::string label;     // the scene, under the bars
    std::string sublabel;  // the backend, under the label
    double skipOn = std::numeric_limits<double>::quiet_NaN();
    double skipOff = std::numeric_limits<double>::quiet_NaN();
};

struct BarChart {
    std::string title;     // the dataset and the quantity
    std::string subtitle;  // the machine
    std::string footer;    // provenance, bottom right
    std::string unit;      // over the y axis
    int valueDecimals = 1;  // of the numbers printed above the bars
    std::vector<BarGroup> groups;
};

// Renders `chart` and writes it as a PNG to `path`. Labels use the TrueType font
// named by $BOLDCAST_CHART_FONT (a file or a font name; default DejaVuSans) and a
// built-in bitmap font when that cannot be loaded. Throws IoError naming
// `reportedPath` (the file the caller will rename `path` to) when writing fails.
void writeBarChartPng(const BarChart& chart, const std::string& path, const std::string& reportedPath);

}  // namespace boldcast::bench
