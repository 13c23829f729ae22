#include "boldcast/scene_text.h"

#include <cmath>
#include <cstdlib>
#include <iterator>

#include "boldcast/error.h"

namespace boldcast {

int modeFromName(const std::string& name, const std::string& field) {
    for (size_t i = 0; i < std::size(kModeNames); ++i)
        if (name == kModeNames[i]) return static_cast<int>(i);
    throw FormatError(field, "", name, "expected combined, structural, activity, mip or minip");
}

int blendFromName(const std::string& name, const std::string& field) {
    if (name == "additive") return shared::kBlendAdditive;
    if (name == "over") return shared::kBlendActivityOverAnatomy;
    throw FormatError(field, "", name, "expected additive or over");
}

std::vector<double> parseNumbers(const std::string& text, const std::string& field, size_t minCount, size_t maxCount) {
    std::vector<double> v;
    size_t at = 0;
    while (at <= text.size()) {
        const size_t comma = text.find(',', at);
        const std::string part = text.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
        char* end = nullptr;
        const double x = std::strtod(part.c_str(), &end);
        if (part.empty() || *end || !std::isfinite(x)) throw FormatError(field, "", text, "'" + part + "' is not a number");
        v.push_back(x);
        if (comma == std::string::npos) break;
        at = comma + 1;
    }
    if (v.size() < minCount || v.size() > maxCount)
        throw FormatError(field, "", text, "expected " + toString(minCount) + (minCount == maxCount ? "" : ".." + toString(maxCount)) + " comma-separated numbers");
    return v;
}

void parseThreshold(const std::string& text, const std::string& field, double& positive, double& negative) {
    const std::vector<double> t = parseNumbers(text, field, 1, 2);
    positive = t[0];
    negative = t.size() > 1 ? t[1] : t[0];
}

ClipPlane parseClipPlane(const std::string& text, const std::string& field) {
    const std::vector<double> v = parseNumbers(text, field, 4, 4);
    if (v[0] == 0 && v[1] == 0 && v[2] == 0) throw FormatError(field, "", text, "the normal must not be zero");
    return ClipPlane{{v[0], v[1], v[2]}, v[3]};
}

}  // namespace boldcast
