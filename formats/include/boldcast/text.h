// Small text helpers shared by the parsers of names, flags and tables.
#pragma once

#include <cctype>
#include <string>

namespace boldcast {

inline std::string toLower(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

inline std::string trimmed(const std::string& s) {
    const char* ws = " \t\r\n\f\v";
    const size_t b = s.find_first_not_of(ws);
    if (b == std::string::npos) return "";
    return s.substr(b, s.find_last_not_of(ws) - b + 1);
}

// Case-insensitive suffix test; `lowerSuffix` is given in lower case (".nii.gz").
inline bool endsWithNoCase(const std::string& s, const std::string& lowerSuffix) {
    if (s.size() < lowerSuffix.size()) return false;
    for (size_t i = 0; i < lowerSuffix.size(); ++i)
        if (std::tolower(static_cast<unsigned char>(s[s.size() - lowerSuffix.size() + i])) != lowerSuffix[i]) return false;
    return true;
}

}  // namespace boldcast
