// A 5×7 bitmap font for chart labels when no TrueType font can be loaded, so a
// chart never loses its numbers. Uppercase only: lowercase letters are drawn as
// uppercase, characters without a glyph as '?'.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace boldcast::bench {

constexpr int kGlyphWidth = 5;
constexpr int kGlyphHeight = 7;
constexpr int kGlyphAdvance = 6;  // glyph plus one column of spacing

// Seven rows, top first; bit 4 of each row is the leftmost column.
using GlyphRows = std::array<uint8_t, kGlyphHeight>;

// The glyph drawn for one Unicode code point.
const GlyphRows& glyphFor(char32_t codePoint);

// The code points of UTF-8 text, each with the bytes it came from (so text can be
// cut between characters). Malformed bytes come out one each as U+FFFD.
struct CodePoint {
    char32_t value;
    std::string bytes;
};
std::vector<CodePoint> decodeUtf8(const std::string& text);

}  // namespace boldcast::bench
