// Small text helpers shared by the parsers of names, flags and tables.
#pragma once

#include <cctype>
#include <string>
#include <vector>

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

// A tab-separated row's fields, empty ones kept (BIDS tables: events, confounds).
inline std::vector<std::string> splitTabs(const std::string& line) {
    std::vector<std::string> fields;
    size_t start = 0;
    for (;;) {
        const size_t tab = line.find('\t', start);
        if (tab == std::string::npos) {
            fields.push_back(line.substr(start));
            return fields;
        }
        fields.push_back(line.substr(start, tab - start));
        start = tab + 1;
    }
}

// A table cell without the spaces and carriage returns around it (tabs are the separators).
inline std::string trimSpaces(const std::string& s) {
    size_t b = 0, e = s.size();
    while (b < e && (s[b] == ' ' || s[b] == '\r')) ++b;
    while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\r')) --e;
    return s.substr(b, e - b);
}

// Case-insensitive suffix test; `lowerSuffix` is given in lower case (".nii.gz").
inline bool endsWithNoCase(const std::string& s, const std::string& lowerSuffix) {
    if (s.size() < lowerSuffix.size()) return false;
    for (size_t i = 0; i < lowerSuffix.size(); ++i)
        if (std::tolower(static_cast<unsigned char>(s[s.size() - lowerSuffix.size() + i])) != lowerSuffix[i]) return false;
    return true;
}

}  // namespace boldcast
