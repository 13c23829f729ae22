// The reports' text: HTML escaping, base64, numbers, prep's figures and the shared style.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>

#include "boldcast/error.h"
#include "boldcast/version.h"
#include "report_parts.h"

namespace boldcast::report {

std::string escapeHtml(const std::string& text) {
    std::string out;
    out.reserve(text.size());
    for (const char c : text) {
        switch (c) {
            case '&': out += "&amp;"; break;
            case '<': out += "&lt;"; break;
            case '>': out += "&gt;"; break;
            case '"': out += "&quot;"; break;
            case '\'': out += "&#39;"; break;
            default: out += c;
        }
    }
    return out;
}

std::string base64(const std::vector<uint8_t>& bytes) {
    static const char* const digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string out;
    out.reserve((bytes.size() + 2) / 3 * 4);
    size_t i = 0;
    for (; i + 3 <= bytes.size(); i += 3) {
        const uint32_t v = uint32_t{bytes[i]} << 16 | uint32_t{bytes[i + 1]} << 8 | bytes[i + 2];
        for (int s = 18; s >= 0; s -= 6) out += digits[(v >> s) & 63];
    }
    const size_t rest = bytes.size() - i;
    if (rest > 0) {
        const uint32_t v = uint32_t{bytes[i]} << 16 | (rest == 2 ? uint32_t{bytes[i + 1]} << 8 : 0);
        out += digits[(v >> 18) & 63];
        out += digits[(v >> 12) & 63];
        out += rest == 2 ? digits[(v >> 6) & 63] : '=';
        out += '=';
    }
    return out;
}

std::string exactNumber(double v) { return Json(v).dump(); }

std::string shortNumber(double v, int digits) {
    if (!std::isfinite(v)) return "n/a";
    char buf[64];
    // %g, but 1234.5 as "1234" or "1235" rather than "1.23e+03": whole digits are never dropped.
    const double mag = v == 0 ? 0 : std::floor(std::log10(std::fabs(v)));
    if (mag >= digits && mag < 15) {
        std::snprintf(buf, sizeof buf, "%.0f", v);
    } else {
        std::snprintf(buf, sizeof buf, "%.*g", digits, v);
    }
    return buf;
}

PrepFigures prepFigures(const Json& summary, const std::string& source) {
    PrepFigures f;
    if (summary.isNull()) return f;
    if (!summary.isObject()) throw FormatError(source, "prep", summary.dump(), "expected prep's summary object");
    const auto number = [&](const char* key, bool& has, double& value) {
        const Json* v = summary.find(key);
        if (!v || v->isNull()) return;
        if (!v->isNumber()) throw FormatError(source, std::string("prep.") + key, v->dump(), "expected a number");
        has = true;
        value = v->asNumber();
    };
    number("seconds", f.hasSeconds, f.seconds);
    number("peak_rss_bytes", f.hasPeakRss, f.peakRssBytes);
    number("censored_fraction", f.hasCensoredFraction, f.censoredFraction);
    if (const Json* c = summary.find("censored_volumes"); c && !c->isNull()) {
        // A count, or the censored volumes themselves.
        if (c->isArray()) {
            f.censoredVolumes = static_cast<int64_t>(c->size());
        } else if (c->isNumber() && c->asNumber() >= 0 && c->asNumber() == std::floor(c->asNumber())) {
            f.censoredVolumes = c->asInt();
        } else {
            throw FormatError(source, "prep.censored_volumes", c->dump(), "expected a count or an array of volumes");
        }
        f.hasCensoredVolumes = true;
    }
    return f;
}

std::string outputPath(const std::string& outputDir, const std::string& relative) {
    return (std::filesystem::path(outputDir) / relative).string();
}

std::string participantPage(const RunRecord& run) {
    const auto sub = run.entities.find("sub");
    return "sub-" + (sub == run.entities.end() ? std::string() : sub->second) + ".html#" + run.id;
}

namespace {

const char* const kStyle = R"css(
body { font: 14px/1.45 "DejaVu Sans", Helvetica, Arial, sans-serif; color: #1d1f21; background: #fafafa; margin: 0 2em 3em; }
h1 { font-size: 1.6em; margin: 0.8em 0 0.2em; }
h2 { font-size: 1.3em; margin: 0 0 0.2em; font-family: "DejaVu Sans Mono", monospace; }
h3 { font-size: 1.05em; margin: 1.2em 0 0.4em; }
nav a { margin-right: 1em; font-family: "DejaVu Sans Mono", monospace; }
section.run { background: #fff; border: 1px solid #d6d6d6; border-radius: 6px; padding: 1em 1.4em; margin: 1.5em 0; }
section.run.failed { border: 2px solid #b00020; }
.entities { color: #555; margin: 0 0 0.6em; }
.error { background: #fde8ea; border-left: 6px solid #b00020; color: #7a0015; padding: 0.8em 1em; font-weight: bold; white-space: pre-wrap; }
figure { display: inline-block; vertical-align: top; margin: 0.6em 1.2em 0.6em 0; }
figure img { display: block; background: #000; image-rendering: auto; }
figcaption { color: #444; font-size: 0.92em; max-width: 720px; margin-top: 0.3em; }
table { border-collapse: collapse; margin: 0.3em 0; }
th, td { border-bottom: 1px solid #e3e3e3; padding: 0.2em 0.8em 0.2em 0; text-align: left; vertical-align: top; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
td code, td.path { font-family: "DejaVu Sans Mono", monospace; font-size: 0.92em; word-break: break-all; }
ul.warnings li { color: #8a5a00; }
.none { color: #777; }
svg { background: #fff; }
svg text { font: 11px "DejaVu Sans", Helvetica, Arial, sans-serif; fill: #333; }
svg .axis { stroke: #333; stroke-width: 1; }
svg .grid { stroke: #e6e6e6; stroke-width: 1; }
svg .event { fill: #cfe3f7; }
svg .series { fill: none; stroke: #c0392b; stroke-width: 1.5; }
svg .fd { fill: none; stroke: #2c3e50; stroke-width: 1.5; }
svg .threshold { stroke: #7f8c8d; stroke-width: 1; stroke-dasharray: 5 3; }
svg .censored { stroke: #b00020; stroke-width: 1; opacity: 0.55; }
svg circle.censored { fill: #b00020; opacity: 1; }
svg .param { fill: none; stroke-width: 1.5; }
svg .param.x { stroke: #1f77b4; }
svg .param.y { stroke: #2ca02c; }
svg .param.z { stroke: #9467bd; }
svg text.param.x { fill: #1f77b4; stroke: none; }
svg text.param.y { fill: #2ca02c; stroke: none; }
svg text.param.z { fill: #9467bd; stroke: none; }
table.group img { display: block; background: #000; }
tr.failed td { background: #fdf0f1; }
details summary { cursor: pointer; }
)css";

}  // namespace

std::string pageStart(const std::string& title) {
    return "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"generator\" content=\"boldcast " +
           escapeHtml(kVersion) + "\">\n<title>" + escapeHtml(title) + "</title>\n<style>" + kStyle + "</style>\n</head>\n<body>\n";
}

std::string pageEnd() { return "<footer><p class=\"none\">boldcast " + escapeHtml(kVersion) + "</p></footer>\n</body>\n</html>\n"; }

}  // namespace boldcast::report
