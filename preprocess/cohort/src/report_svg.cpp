// The reports' plots as inline SVG: the activity time course at the peak voxel, the
// motion (framewise displacement) with its censoring, and the six motion parameters.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "boldcast/simulate.h"
#include "report_parts.h"

namespace boldcast::report {

namespace {

// Pixel numbers in the SVG: two decimals are finer than any screen.
std::string px(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", v);
    return buf;
}

// About `target` round values (1, 2 or 5 times a power of ten apart) across [lo, hi].
std::vector<double> niceTicks(double lo, double hi, int target) {
    std::vector<double> ticks;
    const double span = hi - lo;
    if (!(span > 0)) return {lo};
    const double raw = span / target, mag = std::pow(10.0, std::floor(std::log10(raw))), f = raw / mag;
    const double step = (f < 1.5 ? 1.0 : f < 3.0 ? 2.0 : f < 7.0 ? 5.0 : 10.0) * mag;
    for (double k = std::ceil(lo / step); k * step <= hi + step * 1e-9; k += 1.0)
        ticks.push_back(std::fabs(k) < 1e-9 ? 0.0 : k * step);
    return ticks;
}

// A plot's frame: data ranges mapped into the area inside the margins.
struct Frame {
    double width = 720, height = 236, left = 62, right = 16, top = 28, bottom = 44;
    double x0 = 0, x1 = 1, y0 = 0, y1 = 1;
    double x(double v) const { return left + (v - x0) / (x1 - x0) * (width - left - right); }
    double y(double v) const { return height - bottom - (v - y0) / (y1 - y0) * (height - top - bottom); }
    double plotTop() const { return top; }
    double plotBottom() const { return height - bottom; }
};

std::string svgOpen(const Frame& f, const std::string& cssClass, const std::string& label) {
    return "<svg class=\"" + cssClass + "\" xmlns=\"http://www.w3.org/2000/svg\" width=\"" + px(f.width) + "\" height=\"" +
           px(f.height) + "\" viewBox=\"0 0 " + px(f.width) + " " + px(f.height) + "\" role=\"img\" aria-label=\"" +
           escapeHtml(label) + "\">\n<title>" + escapeHtml(label) + "</title>\n";
}

// Grid lines and tick labels of both axes, the axes themselves and their titles.
std::string axes(const Frame& f, const std::string& xTitle, const std::string& yTitle) {
    std::string s = "<g class=\"axes\">\n";
    for (const double v : niceTicks(f.y0, f.y1, 5)) {
        const std::string y = px(f.y(v));
        s += "<line class=\"grid\" x1=\"" + px(f.left) + "\" x2=\"" + px(f.width - f.right) + "\" y1=\"" + y + "\" y2=\"" + y + "\"/>";
        s += "<text x=\"" + px(f.left - 5) + "\" y=\"" + y + "\" text-anchor=\"end\" dominant-baseline=\"middle\">" +
             escapeHtml(shortNumber(v)) + "</text>\n";
    }
    for (const double v : niceTicks(f.x0, f.x1, 8)) {
        const std::string x = px(f.x(v));
        s += "<line class=\"axis\" x1=\"" + x + "\" x2=\"" + x + "\" y1=\"" + px(f.plotBottom()) + "\" y2=\"" + px(f.plotBottom() + 4) + "\"/>";
        s += "<text x=\"" + x + "\" y=\"" + px(f.plotBottom() + 15) + "\" text-anchor=\"middle\">" + escapeHtml(shortNumber(v)) +
             "</text>\n";
    }
    s += "<line class=\"axis\" x1=\"" + px(f.left) + "\" x2=\"" + px(f.width - f.right) + "\" y1=\"" + px(f.plotBottom()) +
         "\" y2=\"" + px(f.plotBottom()) + "\"/>";
    s += "<line class=\"axis\" x1=\"" + px(f.left) + "\" x2=\"" + px(f.left) + "\" y1=\"" + px(f.plotTop()) + "\" y2=\"" +
         px(f.plotBottom()) + "\"/>\n";
    s += "<text class=\"xlabel\" x=\"" + px((f.left + f.width - f.right) / 2) + "\" y=\"" + px(f.height - 6) +
         "\" text-anchor=\"middle\">" + escapeHtml(xTitle) + "</text>\n";
    const std::string cy = px((f.plotTop() + f.plotBottom()) / 2);
    s += "<text class=\"ylabel\" x=\"14\" y=\"" + cy + "\" text-anchor=\"middle\" transform=\"rotate(-90 14 " + cy + ")\">" +
         escapeHtml(yTitle) + "</text>\n</g>\n";
    return s;
}

double stepSeconds(const RunAnalysis& run, int64_t t) { return static_cast<double>(t) * run.tr; }

// The time axis: the first step's time to the last's (one TR for a run of one step).
void timeRange(Frame& f, const RunAnalysis& run) {
    f.x0 = 0.0;
    f.x1 = run.timesteps > 1 ? stepSeconds(run, run.timesteps - 1) : std::max(run.tr, 1.0);
}

// The censored steps as vertical lines across the plot.
std::string censoredLines(const Frame& f, const RunAnalysis& run) {
    std::string s = "<g class=\"censoring\">\n";
    for (const int64_t t : run.motion.censored) {
        const std::string x = px(f.x(stepSeconds(run, t)));
        s += "<line class=\"censored\" data-step=\"" + std::to_string(t) + "\" x1=\"" + x + "\" x2=\"" + x + "\" y1=\"" +
             px(f.plotTop()) + "\" y2=\"" + px(f.plotBottom()) + "\"><title>step " + std::to_string(t) +
             " censored</title></line>\n";
    }
    return s + "</g>\n";
}

std::string legendText(const Frame& f, double x, const std::string& cssClass, const std::string& text) {
    return "<text class=\"legend " + cssClass + "\" x=\"" + px(x) + "\" y=\"" + px(f.plotTop() - 10) + "\">" + escapeHtml(text) +
           "</text>\n";
}

}  // namespace

std::string timeCourseSvg(const RunAnalysis& run) {
    Frame f;
    timeRange(f, run);
    double lo = -run.thresholdNeg, hi = run.thresholdPos;
    for (const double v : run.timeCourse) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
    }
    const double pad = 0.06 * (hi - lo);
    f.y0 = lo - pad;
    f.y1 = hi + pad;
    const std::string units = unitsLabel(run.units);
    std::string s = svgOpen(f, "timecourse", "activity over time at the peak voxel (" + units + ")");
    s += "<g class=\"events\">\n";
    for (const RunEvent& e : run.events) {
        const double a = std::max(e.onset, f.x0), b = std::min(e.onset + e.duration, f.x1);
        if (!(b > a)) continue;
        const std::string name = e.trialType.empty() ? "task" : e.trialType;
        s += "<rect class=\"event\" x=\"" + px(f.x(a)) + "\" y=\"" + px(f.plotTop()) + "\" width=\"" + px(f.x(b) - f.x(a)) +
             "\" height=\"" + px(f.plotBottom() - f.plotTop()) + "\"><title>" + escapeHtml(name) + ": " +
             escapeHtml(shortNumber(e.onset)) + " s for " + escapeHtml(shortNumber(e.duration)) + " s</title></rect>\n";
    }
    s += "</g>\n";
    s += axes(f, "time (s)", "activity (" + units + ")");
    for (const double thr : {run.thresholdPos, -run.thresholdNeg}) {
        const std::string y = px(f.y(thr));
        s += "<line class=\"threshold\" data-value=\"" + exactNumber(thr) + "\" x1=\"" + px(f.left) + "\" x2=\"" +
             px(f.width - f.right) + "\" y1=\"" + y + "\" y2=\"" + y + "\"><title>display threshold " +
             escapeHtml(shortNumber(thr)) + " " + escapeHtml(units) + "</title></line>\n";
    }
    s += censoredLines(f, run);
    std::string points, values;
    for (size_t t = 0; t < run.timeCourse.size(); ++t) {
        points += (t ? " " : "") + px(f.x(stepSeconds(run, static_cast<int64_t>(t)))) + "," + px(f.y(run.timeCourse[t]));
        values += (t ? " " : "") + exactNumber(run.timeCourse[t]);
    }
    s += "<polyline class=\"series\" data-values=\"" + values + "\" points=\"" + points + "\"/>\n";
    if (run.hasPeak)
        s += "<circle class=\"peak\" cx=\"" + px(f.x(stepSeconds(run, run.peakValueStep))) + "\" cy=\"" + px(f.y(run.peakValue)) +
             "\" r=\"3.5\" fill=\"#c0392b\"/>\n";
    double lx = f.left + 8;
    if (!run.events.empty()) {
        s += legendText(f, lx, "event", "shaded: task events");
        lx += 130;
    }
    const std::string thresholds = run.thresholdPos == run.thresholdNeg
                                       ? "+/-" + shortNumber(run.thresholdPos)
                                       : "+" + shortNumber(run.thresholdPos) + " / -" + shortNumber(run.thresholdNeg);
    s += legendText(f, lx, "threshold", "dashed: display threshold " + thresholds + " " + units);
    lx += 220;
    if (!run.motion.censored.empty()) s += legendText(f, lx, "censored", "red lines: censored steps");
    return s + "</svg>";
}

std::string motionSvg(const RunAnalysis& run) {
    const FileMotion& m = run.motion;
    Frame f;
    timeRange(f, run);
    double hi = m.hasFdCensor ? m.fdCensorMm : 0.0;
    for (const double v : m.framewiseDisplacement)
        if (std::isfinite(v)) hi = std::max(hi, v);
    f.y0 = 0.0;
    f.y1 = hi > 0 ? 1.08 * hi : 1.0;
    std::string s = svgOpen(f, "motion", "framewise displacement over time (mm)");
    s += axes(f, "time (s)", "framewise displacement (mm)");
    if (m.hasFdCensor) {
        const std::string y = px(f.y(m.fdCensorMm));
        s += "<line class=\"threshold\" data-value=\"" + exactNumber(m.fdCensorMm) + "\" x1=\"" + px(f.left) + "\" x2=\"" +
             px(f.width - f.right) + "\" y1=\"" + y + "\" y2=\"" + y + "\"><title>--fd-censor " +
             escapeHtml(shortNumber(m.fdCensorMm)) + " mm</title></line>\n";
    }
    s += censoredLines(f, run);
    // The steps of n/a (the first volume's) have no point.
    std::string points;
    for (size_t t = 0; t < m.framewiseDisplacement.size(); ++t) {
        if (!std::isfinite(m.framewiseDisplacement[t])) continue;
        points += (points.empty() ? "" : " ") + px(f.x(stepSeconds(run, static_cast<int64_t>(t)))) + "," + px(f.y(m.framewiseDisplacement[t]));
    }
    s += "<polyline class=\"fd\" points=\"" + points + "\"/>\n";
    for (const int64_t t : run.motion.censored) {
        const size_t i = static_cast<size_t>(t);
        const double v = i < m.framewiseDisplacement.size() && std::isfinite(m.framewiseDisplacement[i]) ? m.framewiseDisplacement[i] : 0.0;
        s += "<circle class=\"censored\" data-step=\"" + std::to_string(t) + "\" cx=\"" + px(f.x(stepSeconds(run, t))) + "\" cy=\"" +
             px(f.y(v)) + "\" r=\"3\"/>\n";
    }
    double lx = f.left + 8;
    if (m.hasFdCensor) {
        s += legendText(f, lx, "threshold", "dashed: --fd-censor " + shortNumber(m.fdCensorMm) + " mm");
        lx += 170;
    }
    if (!run.motion.censored.empty()) s += legendText(f, lx, "censored", "red: censored volumes");
    return s + "</svg>";
}

std::string motionParametersSvg(const RunAnalysis& run, bool rotations) {
    const FileMotion& m = run.motion;
    static const char* const kAxis[3] = {"x", "y", "z"};
    // The file records radians; people read degrees.
    const double scale = rotations ? 180.0 / 3.14159265358979323846 : 1.0;
    const size_t first = rotations ? 3 : 0;
    Frame f;
    timeRange(f, run);
    double lo = 0.0, hi = 0.0;
    for (size_t p = first; p < first + 3; ++p)
        for (const double v : m.parameters[p]) {
            lo = std::min(lo, v * scale);
            hi = std::max(hi, v * scale);
        }
    const double pad = hi > lo ? 0.06 * (hi - lo) : 1.0;
    f.y0 = lo - pad;
    f.y1 = hi + pad;
    const std::string unit = rotations ? "degrees" : "mm";
    std::string s = svgOpen(f, std::string("motion-parameters ") + (rotations ? "rotations" : "translations"),
                            std::string(rotations ? "rotations" : "translations") + " of the head over time (" + unit + ")");
    s += axes(f, "time (s)", std::string(rotations ? "rotation" : "translation") + " (" + unit + ")");
    s += censoredLines(f, run);
    for (size_t p = first; p < first + 3; ++p) {
        std::string points, values;
        for (size_t t = 0; t < m.parameters[p].size(); ++t) {
            points += (t ? " " : "") + px(f.x(stepSeconds(run, static_cast<int64_t>(t)))) + "," + px(f.y(m.parameters[p][t] * scale));
            values += (t ? " " : "") + exactNumber(m.parameters[p][t]);
        }
        s += "<polyline class=\"param " + std::string(kAxis[p - first]) + "\" data-parameter=\"" + kMotionParameterNames[p] + "\" data-scale=\"" +
             exactNumber(scale) + "\" data-values=\"" + values + "\" points=\"" + points + "\"/>\n";
    }
    // The legend: a stroke of each line's colour and its column's name.
    double lx = f.left + 8;
    const std::string ly = px(f.plotTop() - 14);
    for (size_t p = first; p < first + 3; ++p) {
        s += "<line class=\"param " + std::string(kAxis[p - first]) + "\" x1=\"" + px(lx) + "\" x2=\"" + px(lx + 16) + "\" y1=\"" + ly +
             "\" y2=\"" + ly + "\"/>";
        s += legendText(f, lx + 20, std::string("param ") + kAxis[p - first], kMotionParameterNames[p]);
        lx += 90;
    }
    if (!m.censored.empty()) s += legendText(f, lx + 10, "censored", "red lines: censored steps");
    return s + "</svg>";
}

}  // namespace boldcast::report
