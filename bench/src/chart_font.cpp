#include "chart_font.h"

#include <map>
#include <stdexcept>

namespace boldcast::bench {

namespace {

// Each glyph as seven rows of five columns, '#' for ink, rows separated by spaces.
struct GlyphSource {
    char32_t codePoint;
    const char* rows;
};

constexpr GlyphSource kGlyphs[] = {
    {U' ', "..... ..... ..... ..... ..... ..... ....."},
    {U'A', ".###. #...# #...# ##### #...# #...# #...#"},
    {U'B', "####. #...# #...# ####. #...# #...# ####."},
    {U'C', ".###. #...# #.... #.... #.... #...# .###."},
    {U'D', "####. #...# #...# #...# #...# #...# ####."},
    {U'E', "##### #.... #.... ####. #.... #.... #####"},
    {U'F', "##### #.... #.... ####. #.... #.... #...."},
    {U'G', ".###. #...# #.... #.### #...# #...# .####"},
    {U'H', "#...# #...# #...# ##### #...# #...# #...#"},
    {U'I', ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###."},
    {U'J', "..### ...#. ...#. ...#. ...#. #..#. .##.."},
    {U'K', "#...# #..#. #.#.. ##... #.#.. #..#. #...#"},
    {U'L', "#.... #.... #.... #.... #.... #.... #####"},
    {U'M', "#...# ##.## #.#.# #.#.# #...# #...# #...#"},
    {U'N', "#...# #...# ##..# #.#.# #..## #...# #...#"},
    {U'O', ".###. #...# #...# #...# #...# #...# .###."},
    {U'P', "####. #...# #...# ####. #.... #.... #...."},
    {U'Q', ".###. #...# #...# #...# #.#.# #..#. .##.#"},
    {U'R', "####. #...# #...# ####. #.#.. #..#. #...#"},
    {U'S', ".#### #.... #.... .###. ....# ....# ####."},
    {U'T', "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#.."},
    {U'U', "#...# #...# #...# #...# #...# #...# .###."},
    {U'V', "#...# #...# #...# #...# #...# .#.#. ..#.."},
    {U'W', "#...# #...# #...# #.#.# #.#.# #.#.# .#.#."},
    {U'X', "#...# #...# .#.#. ..#.. .#.#. #...# #...#"},
    {U'Y', "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#.."},
    {U'Z', "##### ....# ...#. ..#.. .#... #.... #####"},
    {U'0', ".###. #...# #..## #.#.# ##..# #...# .###."},
    {U'1', "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###."},
    {U'2', ".###. #...# ....# ...#. ..#.. .#... #####"},
    {U'3', "##### ...#. ..#.. ...#. ....# #...# .###."},
    {U'4', "...#. ..##. .#.#. #..#. ##### ...#. ...#."},
    {U'5', "##### #.... ####. ....# ....# #...# .###."},
    {U'6', "..##. .#... #.... ####. #...# #...# .###."},
    {U'7', "##### ....# ...#. ..#.. .#... .#... .#..."},
    {U'8', ".###. #...# #...# .###. #...# #...# .###."},
    {U'9', ".###. #...# #...# .#### ....# ...#. .##.."},
    {U'.', "..... ..... ..... ..... ..... .##.. .##.."},
    {U',', "..... ..... ..... ..... .##.. ..#.. .#..."},
    {U':', "..... .##.. .##.. ..... .##.. .##.. ....."},
    {U';', "..... .##.. .##.. ..... .##.. ..#.. .#..."},
    {U'(', "...#. ..#.. .#... .#... .#... ..#.. ...#."},
    {U')', ".#... ..#.. ...#. ...#. ...#. ..#.. .#..."},
    {U'[', ".###. .#... .#... .#... .#... .#... .###."},
    {U']', ".###. ...#. ...#. ...#. ...#. ...#. .###."},
    {U'<', "...#. ..#.. .#... #.... .#... ..#.. ...#."},
    {U'>', ".#... ..#.. ...#. ....# ...#. ..#.. .#..."},
    {U'%', "##... ##..# ...#. ..#.. .#... #..## ...##"},
    {U'-', "..... ..... ..... ##### ..... ..... ....."},
    {U'+', "..... ..#.. ..#.. ##### ..#.. ..#.. ....."},
    {U'=', "..... ..... ##### ..... ##### ..... ....."},
    {U'/', "..... ....# ...#. ..#.. .#... #.... ....."},
    {U'_', "..... ..... ..... ..... ..... ..... #####"},
    {U'@', ".###. #...# ....# .##.# #.#.# #.#.# .###."},
    {U'#', ".#.#. .#.#. ##### .#.#. ##### .#.#. .#.#."},
    {U'*', "..... ..#.. #.#.# .###. #.#.# ..#.. ....."},
    {U'&', ".##.. #..#. #.#.. .#... #.#.# #..#. .##.#"},
    {U'!', "..#.. ..#.. ..#.. ..#.. ..#.. ..... ..#.."},
    {U'?', ".###. #...# ....# ...#. ..#.. ..... ..#.."},
    {U'\'', "..#.. ..#.. .#... ..... ..... ..... ....."},
    {U'"', ".#.#. .#.#. ..... ..... ..... ..... ....."},
    {U'\u00d7', "..... #...# .#.#. ..#.. .#.#. #...# ....."},  // multiplication sign
};

GlyphRows parseRows(const GlyphSource& g) {
    GlyphRows rows{};
    const char* p = g.rows;
    for (int r = 0; r < kGlyphHeight; ++r) {
        for (int c = 0; c < kGlyphWidth; ++c, ++p) {
            if (*p != '#' && *p != '.')
                throw std::logic_error("chart font: glyph U+" + std::to_string(static_cast<unsigned>(g.codePoint)) +
                                       " is not 7 rows of 5 columns");
            if (*p == '#') rows[static_cast<size_t>(r)] |= static_cast<uint8_t>(1u << (kGlyphWidth - 1 - c));
        }
        if (r + 1 < kGlyphHeight && *p++ != ' ')
            throw std::logic_error("chart font: glyph U+" + std::to_string(static_cast<unsigned>(g.codePoint)) +
                                   " is not 7 rows of 5 columns");
    }
    return rows;
}

const std::map<char32_t, GlyphRows>& glyphTable() {
    static const std::map<char32_t, GlyphRows> table = [] {
        std::map<char32_t, GlyphRows> t;
        for (const GlyphSource& g : kGlyphs) t[g.codePoint] = parseRows(g);
        return t;
    }();
    return table;
}

}  // namespace

const GlyphRows& glyphFor(char32_t codePoint) {
    if (codePoint >= U'a' && codePoint <= U'z') codePoint -= U'a' - U'A';
    // Dashes and the minus sign all look like a hyphen at this size.
    if (codePoint == U'\u2013' || codePoint == U'\u2014' || codePoint == U'\u2212') codePoint = U'-';
    const auto& table = glyphTable();
    const auto it = table.find(codePoint);
    return it != table.end() ? it->second : table.at(U'?');
}

std::vector<CodePoint> decodeUtf8(const std::string& text) {
    std::vector<CodePoint> out;
    size_t i = 0;
    while (i < text.size()) {
        const auto lead = static_cast<unsigned char>(text[i]);
        size_t length = 0;
        char32_t value = 0;
        if (lead < 0x80) {
            length = 1;
            value = lead;
        } else if ((lead & 0xE0) == 0xC0) {
            length = 2;
            value = lead & 0x1Fu;
        } else if ((lead & 0xF0) == 0xE0) {
            length = 3;
            value = lead & 0x0Fu;
        } else if ((lead & 0xF8) == 0xF0) {
            length = 4;
            value = lead & 0x07u;
        }
        bool valid = length > 0 && i + length <= text.size();
        for (size_t k = 1; valid && k < length; ++k) {
            const auto cont = static_cast<unsigned char>(text[i + k]);
            if ((cont & 0xC0) != 0x80) valid = false;
            value = (value << 6) | (cont & 0x3Fu);
        }
        if (!valid) {
            out.push_back({U'\ufffd', text.substr(i, 1)});
            ++i;
            continue;
        }
        out.push_back({value, text.substr(i, length)});
        i += length;
    }
    return out;
}

}  // namespace boldcast::bench
