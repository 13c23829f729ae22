// Colour lookup tables: the built-in maps and the .lut reader (ImageJ / MRIcron
// binary and text layouts).
#include "boldcast/lut.h"
#include "boldcast/text.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <system_error>

#include "boldcast/error.h"

namespace boldcast {
namespace {

// ---------------------------------------------------------------------------
// Embedded tables. Generated once from Debian's mricron-data files
// (/usr/share/mricron/lut), so that the built-in maps never depend on what is
// installed: for each file, entry i = (byte[i], byte[256 + i], byte[512 + i]).
// ---------------------------------------------------------------------------

// NIH.lut from Debian's mricron-data, as (R, G, B) per entry.
constexpr uint8_t kNih[256][3] = {
    {0, 0, 0}, {5, 0, 11}, {11, 0, 22}, {17, 0, 34}, {22, 0, 45}, {28, 0, 56}, {34, 0, 68}, {39, 0, 79},
    {45, 0, 90}, {51, 0, 102}, {56, 0, 113}, {62, 0, 124}, {68, 0, 136}, {73, 0, 147}, {79, 0, 158}, {85, 0, 170},
    {79, 0, 164}, {74, 0, 159}, {69, 0, 154}, {63, 0, 148}, {58, 0, 143}, {53, 0, 138}, {47, 0, 132}, {42, 0, 127},
    {37, 0, 122}, {31, 0, 116}, {26, 0, 111}, {21, 0, 106}, {15, 0, 100}, {10, 0, 95}, {5, 0, 90}, {0, 0, 85},
    {0, 0, 90}, {0, 0, 95}, {0, 0, 100}, {0, 0, 106}, {0, 0, 111}, {0, 0, 116}, {0, 0, 122}, {0, 0, 127},
    {0, 0, 132}, {0, 0, 138}, {0, 0, 143}, {0, 0, 148}, {0, 0, 154}, {0, 0, 159}, {0, 0, 164}, {0, 0, 170},
    {0, 0, 175}, {0, 0, 180}, {0, 0, 185}, {0, 0, 191}, {0, 0, 196}, {0, 0, 201}, {0, 0, 207}, {0, 0, 212},
    {0, 0, 217}, {0, 0, 223}, {0, 0, 228}, {0, 0, 233}, {0, 0, 239}, {0, 0, 244}, {0, 0, 249}, {0, 0, 255},
    {0, 5, 255}, {0, 10, 255}, {0, 15, 255}, {0, 21, 255}, {0, 26, 255}, {0, 31, 255}, {0, 37, 255}, {0, 42, 255},
    {0, 47, 255}, {0, 53, 255}, {0, 58, 255}, {0, 63, 255}, {0, 69, 255}, {0, 74, 255}, {0, 79, 255}, {0, 85, 255},
    {0, 90, 249}, {0, 95, 244}, {0, 100, 239}, {0, 106, 233}, {0, 111, 228}, {0, 116, 223}, {0, 122, 217}, {0, 127, 212},
    {0, 132, 207}, {0, 138, 201}, {0, 143, 196}, {0, 148, 191}, {0, 154, 185}, {0, 159, 180}, {0, 164, 175}, {0, 170, 170},
    {0, 175, 170}, {0, 180, 170}, {0, 185, 170}, {0, 191, 170}, {0, 196, 170}, {0, 201, 170}, {0, 207, 170}, {0, 212, 170},
    {0, 217, 170}, {0, 223, 170}, {0, 228, 170}, {0, 233, 170}, {0, 239, 170}, {0, 244, 170}, {0, 249, 170}, {0, 255, 170},
    {0, 255, 159}, {0, 255, 148}, {0, 255, 138}, {0, 255, 127}, {0, 255, 116}, {0, 255, 106}, {0, 255, 95}, {0, 255, 85},
    {0, 255, 74}, {0, 255, 63}, {0, 255, 53}, {0, 255, 42}, {0, 255, 31}, {0, 255, 21}, {0, 255, 10}, {0, 255, 0},
    {5, 255, 5}, {10, 255, 10}, {15, 255, 15}, {21, 255, 21}, {26, 255, 26}, {31, 255, 31}, {37, 255, 37}, {42, 255, 42},
    {47, 255, 47}, {53, 255, 53}, {58, 255, 58}, {63, 255, 63}, {69, 255, 69}, {74, 255, 74}, {79, 255, 79}, {85, 255, 85},
    {95, 255, 79}, {106, 255, 74}, {116, 255, 69}, {127, 255, 63}, {138, 255, 58}, {148, 255, 53}, {159, 255, 47}, {170, 255, 42},
    {180, 255, 37}, {191, 255, 31}, {201, 255, 26}, {212, 255, 21}, {223, 255, 15}, {233, 255, 10}, {244, 255, 5}, {255, 255, 0},
    {255, 249, 0}, {255, 244, 0}, {255, 239, 0}, {255, 233, 0}, {255, 228, 0}, {255, 223, 0}, {255, 217, 0}, {255, 212, 0},
    {255, 207, 0}, {255, 201, 0}, {255, 196, 0}, {255, 191, 0}, {255, 185, 0}, {255, 180, 0}, {255, 175, 0}, {255, 170, 0},
    {255, 164, 0}, {255, 159, 0}, {255, 154, 0}, {255, 148, 0}, {255, 143, 0}, {255, 138, 0}, {255, 132, 0}, {255, 127, 0},
    {255, 122, 0}, {255, 116, 0}, {255, 111, 0}, {255, 106, 0}, {255, 100, 0}, {255, 95, 0}, {255, 90, 0}, {255, 85, 0},
    {255, 81, 0}, {255, 78, 0}, {255, 75, 0}, {255, 71, 0}, {255, 68, 0}, {255, 65, 0}, {255, 62, 0}, {255, 58, 0},
    {255, 55, 0}, {255, 52, 0}, {255, 49, 0}, {255, 45, 0}, {255, 42, 0}, {255, 39, 0}, {255, 35, 0}, {255, 32, 0},
    {255, 29, 0}, {255, 26, 0}, {255, 22, 0}, {255, 19, 0}, {255, 16, 0}, {255, 13, 0}, {255, 9, 0}, {255, 6, 0},
    {255, 3, 0}, {255, 0, 0}, {252, 0, 0}, {250, 0, 0}, {248, 0, 0}, {246, 0, 0}, {243, 0, 0}, {241, 0, 0},
    {239, 0, 0}, {237, 0, 0}, {234, 0, 0}, {232, 0, 0}, {230, 0, 0}, {228, 0, 0}, {225, 0, 0}, {223, 0, 0},
    {221, 0, 0}, {219, 0, 0}, {216, 0, 0}, {214, 0, 0}, {212, 0, 0}, {210, 0, 0}, {208, 0, 0}, {205, 0, 0},
    {203, 0, 0}, {201, 0, 0}, {199, 0, 0}, {196, 0, 0}, {194, 0, 0}, {192, 0, 0}, {190, 0, 0}, {187, 0, 0},
    {185, 0, 0}, {183, 0, 0}, {181, 0, 0}, {178, 0, 0}, {176, 0, 0}, {174, 0, 0}, {173, 0, 0}, {0, 0, 0},
};

// 5redyell.lut from Debian's mricron-data, as (R, G, B) per entry.
constexpr uint8_t kRedYell[256][3] = {
    {0, 0, 0}, {192, 1, 0}, {192, 2, 0}, {192, 3, 0}, {193, 4, 0}, {193, 5, 0}, {193, 6, 0}, {193, 7, 0},
    {194, 8, 0}, {194, 9, 0}, {194, 10, 0}, {194, 11, 0}, {195, 12, 0}, {195, 13, 0}, {195, 14, 0}, {195, 15, 0},
    {196, 16, 0}, {196, 17, 0}, {196, 18, 0}, {196, 19, 0}, {197, 20, 0}, {197, 21, 0}, {197, 22, 0}, {197, 23, 0},
    {198, 24, 0}, {198, 25, 0}, {198, 26, 0}, {198, 27, 0}, {199, 28, 0}, {199, 29, 0}, {199, 30, 0}, {199, 31, 0},
    {200, 32, 0}, {200, 33, 0}, {200, 34, 0}, {200, 35, 0}, {201, 36, 0}, {201, 37, 0}, {201, 38, 0}, {201, 39, 0},
    {202, 40, 0}, {202, 41, 0}, {202, 42, 0}, {202, 43, 0}, {203, 44, 0}, {203, 45, 0}, {203, 46, 0}, {203, 47, 0},
    {204, 48, 0}, {204, 49, 0}, {204, 50, 0}, {204, 51, 0}, {205, 52, 0}, {205, 53, 0}, {205, 54, 0}, {205, 55, 0},
    {206, 56, 0}, {206, 57, 0}, {206, 58, 0}, {206, 59, 0}, {207, 60, 0}, {207, 61, 0}, {207, 62, 0}, {207, 63, 0},
    {208, 64, 0}, {208, 65, 0}, {208, 66, 0}, {208, 67, 0}, {209, 68, 0}, {209, 69, 0}, {209, 70, 0}, {209, 71, 0},
    {210, 72, 0}, {210, 73, 0}, {210, 74, 0}, {210, 75, 0}, {211, 76, 0}, {211, 77, 0}, {211, 78, 0}, {211, 79, 0},
    {212, 80, 0}, {212, 81, 0}, {212, 82, 0}, {212, 83, 0}, {213, 84, 0}, {213, 85, 0}, {213, 86, 0}, {213, 87, 0},
    {214, 88, 0}, {214, 89, 0}, {214, 90, 0}, {214, 91, 0}, {215, 92, 0}, {215, 93, 0}, {215, 94, 0}, {215, 95, 0},
    {216, 96, 0}, {216, 97, 0}, {216, 98, 0}, {216, 99, 0}, {217, 100, 0}, {217, 101, 0}, {217, 102, 0}, {217, 103, 0},
    {218, 104, 0}, {218, 105, 0}, {218, 106, 0}, {218, 107, 0}, {219, 108, 0}, {219, 109, 0}, {219, 110, 0}, {219, 111, 0},
    {220, 112, 0}, {220, 113, 0}, {220, 114, 0}, {220, 115, 0}, {221, 116, 0}, {221, 117, 0}, {221, 118, 0}, {221, 119, 0},
    {222, 120, 0}, {222, 121, 0}, {222, 122, 0}, {222, 123, 0}, {223, 124, 0}, {223, 125, 0}, {223, 126, 0}, {223, 127, 0},
    {224, 128, 0}, {224, 129, 0}, {224, 130, 0}, {224, 131, 0}, {225, 132, 0}, {225, 133, 0}, {225, 134, 0}, {225, 135, 0},
    {226, 136, 0}, {226, 137, 0}, {226, 138, 0}, {226, 139, 0}, {227, 140, 0}, {227, 141, 0}, {227, 142, 0}, {227, 143, 0},
    {228, 144, 0}, {228, 145, 0}, {228, 146, 0}, {228, 147, 0}, {229, 148, 0}, {229, 149, 0}, {229, 150, 0}, {229, 151, 0},
    {230, 152, 0}, {230, 153, 0}, {230, 154, 0}, {230, 155, 0}, {231, 156, 0}, {231, 157, 0}, {231, 158, 0}, {231, 159, 0},
    {232, 160, 0}, {232, 161, 0}, {232, 162, 0}, {232, 163, 0}, {233, 164, 0}, {233, 165, 0}, {233, 166, 0}, {233, 167, 0},
    {234, 168, 0}, {234, 169, 0}, {234, 170, 0}, {234, 171, 0}, {235, 172, 0}, {235, 173, 0}, {235, 174, 0}, {235, 175, 0},
    {236, 176, 0}, {236, 177, 0}, {236, 178, 0}, {236, 179, 0}, {237, 180, 0}, {237, 181, 0}, {237, 182, 0}, {237, 183, 0},
    {238, 184, 0}, {238, 185, 0}, {238, 186, 0}, {238, 187, 0}, {239, 188, 0}, {239, 189, 0}, {239, 190, 0}, {239, 191, 0},
    {240, 192, 0}, {240, 193, 0}, {240, 194, 0}, {240, 195, 0}, {241, 196, 0}, {241, 197, 0}, {241, 198, 0}, {241, 199, 0},
    {242, 200, 0}, {242, 201, 0}, {242, 202, 0}, {242, 203, 0}, {243, 204, 0}, {243, 205, 0}, {243, 206, 0}, {243, 207, 0},
    {244, 208, 0}, {244, 209, 0}, {244, 210, 0}, {244, 211, 0}, {245, 212, 0}, {245, 213, 0}, {245, 214, 0}, {245, 215, 0},
    {246, 216, 0}, {246, 217, 0}, {246, 218, 0}, {246, 219, 0}, {247, 220, 0}, {247, 221, 0}, {247, 222, 0}, {247, 223, 0},
    {248, 224, 0}, {248, 225, 0}, {248, 226, 0}, {248, 227, 0}, {249, 228, 0}, {249, 229, 0}, {249, 230, 0}, {249, 231, 0},
    {250, 232, 0}, {250, 233, 0}, {250, 234, 0}, {250, 235, 0}, {251, 236, 0}, {251, 237, 0}, {251, 238, 0}, {251, 239, 0},
    {252, 240, 0}, {252, 241, 0}, {252, 242, 0}, {252, 243, 0}, {253, 244, 0}, {253, 245, 0}, {253, 246, 0}, {253, 247, 0},
    {254, 248, 0}, {254, 249, 0}, {254, 250, 0}, {254, 251, 0}, {255, 252, 0}, {255, 253, 0}, {255, 254, 0}, {255, 255, 0},
};

// 6bluegrn.lut from Debian's mricron-data, as (R, G, B) per entry.
constexpr uint8_t kBlueGrn[256][3] = {
    {0, 0, 0}, {0, 1, 222}, {0, 2, 221}, {0, 3, 221}, {0, 4, 219}, {0, 5, 219}, {0, 6, 218}, {0, 7, 218},
    {0, 8, 216}, {0, 9, 216}, {0, 10, 215}, {0, 11, 215}, {0, 12, 213}, {0, 13, 213}, {0, 14, 212}, {0, 15, 212},
    {0, 16, 210}, {0, 17, 210}, {0, 18, 209}, {0, 19, 209}, {0, 20, 207}, {0, 21, 207}, {0, 22, 206}, {0, 23, 206},
    {0, 24, 204}, {0, 25, 204}, {0, 26, 203}, {0, 27, 203}, {0, 28, 201}, {0, 29, 201}, {0, 30, 200}, {0, 31, 200},
    {0, 32, 198}, {0, 33, 198}, {0, 34, 197}, {0, 35, 197}, {0, 36, 195}, {0, 37, 195}, {0, 38, 194}, {0, 39, 194},
    {0, 40, 192}, {0, 41, 192}, {0, 42, 191}, {0, 43, 191}, {0, 44, 189}, {0, 45, 189}, {0, 46, 188}, {0, 47, 188},
    {0, 48, 186}, {0, 49, 186}, {0, 50, 185}, {0, 51, 185}, {0, 52, 183}, {0, 53, 183}, {0, 54, 182}, {0, 55, 182},
    {0, 56, 180}, {0, 57, 180}, {0, 58, 179}, {0, 59, 179}, {0, 60, 177}, {0, 61, 177}, {0, 62, 176}, {0, 63, 176},
    {0, 64, 174}, {0, 65, 174}, {0, 66, 173}, {0, 67, 173}, {0, 68, 171}, {0, 69, 171}, {0, 70, 170}, {0, 71, 170},
    {0, 72, 168}, {0, 73, 168}, {0, 74, 167}, {0, 75, 167}, {0, 76, 165}, {0, 77, 165}, {0, 78, 164}, {0, 79, 164},
    {0, 80, 162}, {0, 81, 162}, {0, 82, 161}, {0, 83, 161}, {0, 84, 159}, {0, 85, 159}, {0, 86, 158}, {0, 87, 158},
    {0, 88, 156}, {0, 89, 156}, {0, 90, 155}, {0, 91, 155}, {0, 92, 153}, {0, 93, 153}, {0, 94, 152}, {0, 95, 152},
    {0, 96, 150}, {0, 97, 150}, {0, 98, 149}, {0, 99, 149}, {0, 100, 147}, {0, 101, 147}, {0, 102, 146}, {0, 103, 146},
    {0, 104, 144}, {0, 105, 144}, {0, 106, 143}, {0, 107, 143}, {0, 108, 141}, {0, 109, 141}, {0, 110, 140}, {0, 111, 140},
    {0, 112, 138}, {0, 113, 138}, {0, 114, 137}, {0, 115, 137}, {0, 116, 135}, {0, 117, 135}, {0, 118, 134}, {0, 119, 134},
    {0, 120, 132}, {0, 121, 132}, {0, 122, 131}, {0, 123, 131}, {0, 124, 129}, {0, 125, 129}, {0, 126, 128}, {0, 127, 128},
    {0, 128, 126}, {0, 129, 126}, {0, 130, 125}, {0, 131, 125}, {0, 132, 123}, {0, 133, 123}, {0, 134, 122}, {0, 135, 122},
    {0, 136, 120}, {0, 137, 120}, {0, 138, 119}, {0, 139, 119}, {0, 140, 117}, {0, 141, 117}, {0, 142, 116}, {0, 143, 116},
    {0, 144, 114}, {0, 145, 114}, {0, 146, 113}, {0, 147, 113}, {0, 148, 111}, {0, 149, 111}, {0, 150, 110}, {0, 151, 110},
    {0, 152, 108}, {0, 153, 108}, {0, 154, 107}, {0, 155, 107}, {0, 156, 105}, {0, 157, 105}, {0, 158, 104}, {0, 159, 104},
    {0, 160, 102}, {0, 161, 102}, {0, 162, 101}, {0, 163, 101}, {0, 164, 99}, {0, 165, 99}, {0, 166, 98}, {0, 167, 98},
    {0, 168, 96}, {0, 169, 96}, {0, 170, 95}, {0, 171, 95}, {0, 172, 93}, {0, 173, 93}, {0, 174, 92}, {0, 175, 92},
    {0, 176, 90}, {0, 177, 90}, {0, 178, 89}, {0, 179, 89}, {0, 180, 87}, {0, 181, 87}, {0, 182, 86}, {0, 183, 86},
    {0, 184, 84}, {0, 185, 84}, {0, 186, 83}, {0, 187, 83}, {0, 188, 81}, {0, 189, 81}, {0, 190, 80}, {0, 191, 80},
    {0, 192, 78}, {0, 193, 78}, {0, 194, 77}, {0, 195, 77}, {0, 196, 75}, {0, 197, 75}, {0, 198, 74}, {0, 199, 74},
    {0, 200, 72}, {0, 201, 72}, {0, 202, 71}, {0, 203, 71}, {0, 204, 69}, {0, 205, 69}, {0, 206, 68}, {0, 207, 68},
    {0, 208, 66}, {0, 209, 66}, {0, 210, 65}, {0, 211, 65}, {0, 212, 63}, {0, 213, 63}, {0, 214, 62}, {0, 215, 62},
    {0, 216, 60}, {0, 217, 60}, {0, 218, 59}, {0, 219, 59}, {0, 220, 57}, {0, 221, 57}, {0, 222, 56}, {0, 223, 56},
    {0, 224, 54}, {0, 225, 54}, {0, 226, 53}, {0, 227, 53}, {0, 228, 51}, {0, 229, 51}, {0, 230, 50}, {0, 231, 50},
    {0, 232, 48}, {0, 233, 48}, {0, 234, 47}, {0, 235, 47}, {0, 236, 45}, {0, 237, 45}, {0, 238, 44}, {0, 239, 44},
    {0, 240, 42}, {0, 241, 42}, {0, 242, 41}, {0, 243, 41}, {0, 244, 39}, {0, 245, 39}, {0, 246, 38}, {0, 247, 38},
    {0, 248, 36}, {0, 249, 36}, {0, 250, 35}, {0, 251, 35}, {0, 252, 33}, {0, 253, 33}, {0, 254, 32}, {0, 255, 32},
};

const char* const kMricronLutDir = "/usr/share/mricron/lut";


uint8_t toByte(double v01) {
    const double v = std::clamp(v01, 0.0, 1.0) * 255.0;
    return static_cast<uint8_t>(std::lround(v));
}

double ramp(double x, double x0, double x1) { return std::clamp((x - x0) / (x1 - x0), 0.0, 1.0); }

ColourLut fromTriples(const std::string& name, const uint8_t (&t)[256][3]) {
    ColourLut lut;
    lut.name = name;
    for (size_t i = 0; i < 256; ++i) lut.rgb[i] = {t[i][0], t[i][1], t[i][2]};
    return lut;
}

template <class F>
ColourLut fromFormula(const std::string& name, F f) {
    ColourLut lut;
    lut.name = name;
    for (size_t i = 0; i < 256; ++i) {
        const double x = static_cast<double>(i) / 255.0;
        double r = 0, g = 0, b = 0;
        f(x, r, g, b);
        lut.rgb[i] = {toByte(r), toByte(g), toByte(b)};
    }
    return lut;
}

std::string joinedBuiltinNames() {
    std::string s;
    for (const std::string& n : builtinLutNames()) s += (s.empty() ? "" : ", ") + n;
    return s;
}

// --- text .lut parsing -----------------------------------------------------

std::vector<std::string> splitFields(const std::string& line) {
    std::vector<std::string> out;
    std::string cur;
    for (char c : line) {
        if (c == ' ' || c == '\t' || c == ',' || c == '\f' || c == '\v') {
            if (!cur.empty()) out.push_back(cur);
            cur.clear();
        } else {
            cur += c;
        }
    }
    if (!cur.empty()) out.push_back(cur);
    return out;
}

bool isInteger(const std::string& t) {
    size_t i = (!t.empty() && (t[0] == '+' || t[0] == '-')) ? 1 : 0;
    if (i == t.size()) return false;
    for (; i < t.size(); ++i)
        if (!std::isdigit(static_cast<unsigned char>(t[i]))) return false;
    return true;
}

// A token that a person meant as a number (so not a row label such as MRIcron's "S").
bool looksNumeric(const std::string& t) {
    const unsigned char c = static_cast<unsigned char>(t[0]);
    return std::isdigit(c) || c == '+' || c == '-' || c == '.';
}

// Lines split at "\r\n", "\n" or a lone "\r".
std::vector<std::string> splitLines(const std::string& text) {
    std::vector<std::string> lines;
    std::string cur;
    for (size_t i = 0; i < text.size(); ++i) {
        const char c = text[i];
        if (c == '\n' || c == '\r') {
            lines.push_back(cur);
            cur.clear();
            if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
        } else {
            cur += c;
        }
    }
    if (!cur.empty()) lines.push_back(cur);
    return lines;
}

bool looksLikeText(const std::string& bytes) {
    for (char ch : bytes) {
        const unsigned char c = static_cast<unsigned char>(ch);
        if (c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v') continue;
        if (c < 0x20 || c == 0x7f) return false;
    }
    return true;
}

std::string stem(const std::string& path) { return std::filesystem::path(path).stem().string(); }

// Text LUT (ImageJ's layout, and MRIcron's exports): 256 data lines of
// "R G B" or "index R G B", optionally each preceded by one word label (MRIcron
// writes "S<TAB>index<TAB>R<TAB>G<TAB>B"), an optional header line first, and
// blank lines ignored. Every data line must have the layout of the first one;
// an index column must count 0, 1, ..., 255.
ColourLut parseTextLut(const std::string& path, const std::string& text) {
    ColourLut lut;
    lut.name = stem(path);
    const std::vector<std::string> lines = splitLines(text);
    bool layoutKnown = false, tagged = false, sawNonBlank = false;
    size_t nValues = 0;
    int layoutLine = 0;
    size_t entries = 0;
    for (size_t li = 0; li < lines.size(); ++li) {
        std::string line = lines[li];
        if (li == 0 && line.compare(0, 3, "\xEF\xBB\xBF") == 0) line.erase(0, 3);  // UTF-8 byte order mark
        const std::vector<std::string> tok = splitFields(line);
        if (tok.empty()) continue;
        const int lineNo = static_cast<int>(li) + 1;
        const std::string field = "line " + std::to_string(lineNo);
        const bool firstIsWord = !looksNumeric(tok[0]);
        const bool firstNonBlank = !sawNonBlank;
        sawNonBlank = true;
        if (!layoutKnown) {
            const size_t n = tok.size() - (firstIsWord ? 1 : 0);
            bool numbers = n == 3 || n == 4;
            for (size_t k = firstIsWord ? 1 : 0; numbers && k < tok.size(); ++k) numbers = isInteger(tok[k]);
            if (firstNonBlank && firstIsWord && !numbers) continue;  // a header line
            if (n != 3 && n != 4)
                throw FormatError(path, field, trimmed(line),
                                  "expected 3 values (R G B) or 4 (index R G B), integers 0..255; found " +
                                      std::to_string(n));
            layoutKnown = true;
            tagged = firstIsWord;
            nValues = n;
            layoutLine = lineNo;
        }
        if (firstIsWord != tagged)
            throw FormatError(path, field, tok[0],
                              tagged ? "expected a row label first, as on line " + std::to_string(layoutLine)
                                     : "not an integer (colour values are whole numbers 0..255)");
        const size_t off = tagged ? 1 : 0;
        if (tok.size() - off != nValues)
            throw FormatError(path, field, trimmed(line),
                              "has " + std::to_string(tok.size() - off) + " values; line " +
                                  std::to_string(layoutLine) + " has " + std::to_string(nValues) +
                                  (nValues == 3 ? " (R G B)" : " (index R G B)"));
        int v[4] = {0, 0, 0, 0};
        for (size_t k = 0; k < nValues; ++k) {
            const std::string& t = tok[off + k];
            if (!isInteger(t)) throw FormatError(path, field, t, "not an integer (colour values are whole numbers 0..255)");
            const std::string digits = t.substr((t[0] == '+' || t[0] == '-') ? 1 : 0);
            const bool negative = t[0] == '-' && digits.find_first_not_of('0') != std::string::npos;
            if (negative || digits.size() > 9 || std::stol(digits) > 255)
                throw FormatError(path, field, t, k == 0 && nValues == 4 ? "index must be 0..255" : "must be 0..255");
            v[k] = static_cast<int>(std::stol(digits));
        }
        if (entries >= 256) throw FormatError(path, field, trimmed(line), "more than 256 colour entries");
        if (nValues == 4 && v[0] != static_cast<int>(entries))
            throw FormatError(path, field, tok[off],
                              "index out of sequence: expected " + std::to_string(entries));
        const int* c = v + (nValues == 4 ? 1 : 0);
        lut.rgb[entries] = {static_cast<uint8_t>(c[0]), static_cast<uint8_t>(c[1]), static_cast<uint8_t>(c[2])};
        ++entries;
    }
    if (entries != 256)
        throw FormatError(path, "colour entries", std::to_string(entries),
                          "a text LUT needs 256 data lines of R G B or index R G B "
                          "(a binary LUT is 768 or 800 bytes; this file has " +
                              std::to_string(text.size()) + ")");
    return lut;
}

}  // namespace

std::vector<std::string> builtinLutNames() {
    return {"gray", "nih", "hot", "winter", "warm", "cool", "redyell", "bluegrn"};
}

ColourLut builtinLut(const std::string& name) {
    const std::string key = toLower(trimmed(name));
    if (key == "gray")
        return fromFormula("gray", [](double x, double& r, double& g, double& b) { r = g = b = x; });
    if (key == "nih") return fromTriples("nih", kNih);
    if (key == "redyell") return fromTriples("redyell", kRedYell);
    if (key == "bluegrn") return fromTriples("bluegrn", kBlueGrn);
    if (key == "hot")
        // The classic: red ramps over the first third, green the second, blue the last
        // (black -> red -> yellow -> white).
        return fromFormula("hot", [](double x, double& r, double& g, double& b) {
            r = ramp(x, 0.0, 1.0 / 3.0);
            g = ramp(x, 1.0 / 3.0, 2.0 / 3.0);
            b = ramp(x, 2.0 / 3.0, 1.0);
        });
    if (key == "winter")
        // matplotlib's winter: blue (0, 0, 1) -> spring green (0, 1, 0.5).
        return fromFormula("winter", [](double x, double& r, double& g, double& b) {
            r = 0;
            g = x;
            b = 1.0 - 0.5 * x;
        });
    if (key == "warm")
        // Positive activity: dark red (128, 0, 0) -> red (255, 0, 0) over the first
        // quarter, then green rises to yellow (255, 255, 0) at the top, passing orange
        // (255, ~128, 0) near 0.6. Brightness rises monotonically, so stronger activity
        // always reads as hotter, and the weakest is still visibly red on black.
        return fromFormula("warm", [](double x, double& r, double& g, double& b) {
            r = 128.0 / 255.0 + (127.0 / 255.0) * ramp(x, 0.0, 0.25);
            g = ramp(x, 0.25, 1.0);
            b = 0;
        });
    if (key == "cool")
        // Negative activity, the mirror of warm: dark blue (0, 0, 128) -> blue (0, 0, 255)
        // over the first quarter, then green rises to cyan (0, 255, 255) at the top.
        return fromFormula("cool", [](double x, double& r, double& g, double& b) {
            r = 0;
            g = ramp(x, 0.25, 1.0);
            b = 128.0 / 255.0 + (127.0 / 255.0) * ramp(x, 0.0, 0.25);
        });
    throw Error("unknown colour table '" + name + "': the built-in tables are " + joinedBuiltinNames());
}

ColourLut readLutFile(const std::string& path) {
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) throw IoError(path, "is a directory, not a .lut file");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, std::string("cannot open: ") + std::strerror(errno));
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw IoError(path, "read failed");

    if (bytes.size() == 768 || bytes.size() == 800) {
        // Planar: 256 reds, 256 greens, 256 blues; the 800-byte form has NIH Image's
        // 32-byte header ("ICOL", version, colour count, ...) in front.
        const size_t off = bytes.size() - 768;
        ColourLut lut;
        lut.name = stem(path);
        for (size_t i = 0; i < 256; ++i)
            lut.rgb[i] = {static_cast<uint8_t>(bytes[off + i]), static_cast<uint8_t>(bytes[off + 256 + i]),
                          static_cast<uint8_t>(bytes[off + 512 + i])};
        return lut;
    }
    if (bytes.empty() || !looksLikeText(bytes))
        throw FormatError(path, "size", std::to_string(bytes.size()) + " bytes",
                          "not a colour table: a binary LUT has 768 bytes (256 R, 256 G, 256 B) or 800 "
                          "(a 32-byte header and the 768), a text LUT 256 lines of R G B or index R G B");
    return parseTextLut(path, bytes);
}

ColourLut resolveLut(const std::string& nameOrPath) {
    const std::string name = trimmed(nameOrPath);
    const std::string key = toLower(name);
    if (key.empty()) throw Error("colour table: empty name; the built-in tables are " + joinedBuiltinNames());
    for (const std::string& b : builtinLutNames())
        if (key == b) return builtinLut(b);
    if (name.find('/') != std::string::npos || endsWithNoCase(key, ".lut")) return readLutFile(name);

    // MRIcron's tables by name: exactly NAME.lut, else a case-insensitive match.
    const std::filesystem::path dir(kMricronLutDir);
    std::error_code ec;
    const std::filesystem::path exact = dir / (name + ".lut");
    if (std::filesystem::is_regular_file(exact, ec)) return readLutFile(exact.string());
    std::filesystem::directory_iterator it(dir, ec), end;
    for (; !ec && it != end; it.increment(ec)) {
        if (toLower(it->path().filename().string()) == key + ".lut" && it->is_regular_file(ec))
            return readLutFile(it->path().string());
    }
    throw Error("unknown colour table '" + name + "': the built-in tables are " + joinedBuiltinNames() +
                "; otherwise give a .lut file path, or the name of a table in " + kMricronLutDir +
                " (not found: " + exact.string() + ")");
}

}  // namespace boldcast
