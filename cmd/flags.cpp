// Flag values shared by the subcommands.
#include <cmath>
#include <cstdlib>

#include "boldcast/error.h"
#include "commands.h"

namespace boldcast::cmd {

std::vector<double> parseNumbers(const std::string& text, const char* flag, size_t minCount, size_t maxCount) {
    std::vector<double> v;
    size_t at = 0;
    while (at <= text.size()) {
        const size_t comma = text.find(',', at);
        const std::string part = text.substr(at, comma == std::string::npos ? std::string::npos : comma - at);
        char* end = nullptr;
        const double x = std::strtod(part.c_str(), &end);
        if (part.empty() || *end || !std::isfinite(x)) throw FormatError(flag, "", text, "'" + part + "' is not a number");
        v.push_back(x);
        if (comma == std::string::npos) break;
        at = comma + 1;
    }
    if (v.size() < minCount || v.size() > maxCount)
        throw FormatError(flag, "", text, "expected " + toString(minCount) + (minCount == maxCount ? "" : ".." + toString(maxCount)) + " comma-separated numbers");
    return v;
}

}  // namespace boldcast::cmd
