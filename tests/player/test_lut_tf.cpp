// Colour lookup tables (built-in maps, the .lut reader) and opacity transfer
// functions (closed forms, presets, the --tf grammar, empty-space range tests).
#include <catch2/catch.hpp>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <system_error>
#include <vector>

#include "boldcast/error.h"
#include "boldcast/lut.h"
#include "boldcast/render_shared.h"
#include "boldcast/transfer.h"

namespace {

namespace fs = std::filesystem;
using namespace boldcast;
using shared::kTfSize;

const std::string kLutDir = "/usr/share/mricron/lut";

std::string readBytes(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    REQUIRE(in);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// A fresh directory for this process's scratch files, all removed at exit.
std::string scratch(const std::string& name) {
    struct Root {
        fs::path path = fs::temp_directory_path() / ("boldcast_test_lut_" + std::to_string(::getpid()));
        ~Root() {
            std::error_code ec;
            fs::remove_all(path, ec);
        }
    };
    static const Root root;
    const fs::path d = root.path / name;
    fs::remove_all(d);
    fs::create_directories(d);
    return d.string();
}

std::string writeFile(const std::string& dir, const std::string& name, const std::string& content) {
    const std::string p = dir + "/" + name;
    std::ofstream out(p, std::ios::binary);
    out << content;
    REQUIRE(out.good());
    return p;
}

std::array<uint8_t, 3> rawEntry(const std::string& bytes, size_t i) {
    const size_t off = bytes.size() - 768;
    return {static_cast<uint8_t>(bytes[off + i]), static_cast<uint8_t>(bytes[off + 256 + i]),
            static_cast<uint8_t>(bytes[off + 512 + i])};
}

using Rgb = std::array<uint8_t, 3>;
Rgb rgb(int r, int g, int b) { return {static_cast<uint8_t>(r), static_cast<uint8_t>(g), static_cast<uint8_t>(b)}; }

// Text LUT with 256 lines built from f(i) -> "line text", plus an optional header.
template <class F>
std::string textLut(const std::string& header, int lines, F f, const std::string& eol = "\n") {
    std::string s = header.empty() ? "" : header + eol;
    for (int i = 0; i < lines; ++i) s += f(i) + eol;
    return s;
}

template <class E, class F>
E catchAs(F f) {
    try {
        f();
    } catch (const E& e) {
        return e;
    }
    FAIL("expected an exception");
    throw;  // unreachable
}

}  // namespace

// --------------------------------------------------------------------------
// Colour tables
// --------------------------------------------------------------------------

TEST_CASE("built-in colour tables exist under their names, case-insensitively", "[lut]") {
    const std::vector<std::string> names = builtinLutNames();
    CHECK(names == std::vector<std::string>{"gray", "nih", "hot", "winter", "warm", "cool", "redyell", "bluegrn"});
    for (const std::string& n : names) {
        CHECK(builtinLut(n).name == n);
        std::string upper = n;
        for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
        CHECK(resolveLut(upper).rgb == builtinLut(n).rgb);
    }
    const Error e = catchAs<Error>([] { builtinLut("plasma"); });
    CHECK_THAT(e.what(), Catch::Contains("plasma") && Catch::Contains("gray") && Catch::Contains("bluegrn"));
}

TEST_CASE("formula tables have their documented colours", "[lut]") {
    const ColourLut gray = builtinLut("gray");
    for (int i = 0; i < 256; ++i) CHECK(gray.rgb[i] == rgb(i, i, i));

    const ColourLut hot = builtinLut("hot");
    CHECK(hot.rgb[0] == rgb(0, 0, 0));
    CHECK(hot.rgb[85] == rgb(255, 0, 0));
    CHECK(hot.rgb[170] == rgb(255, 255, 0));
    CHECK(hot.rgb[255] == rgb(255, 255, 255));
    CHECK(hot.rgb[40] == rgb(120, 0, 0));  // 3 * 40 / 255 * 255 = 120

    const ColourLut winter = builtinLut("winter");
    for (int i = 0; i < 256; ++i) {
        CHECK(winter.rgb[i][0] == 0);
        CHECK(winter.rgb[i][1] == i);
        CHECK(std::abs(winter.rgb[i][2] - (255.0 - i / 2.0)) <= 0.5);
    }
    CHECK(winter.rgb[0] == rgb(0, 0, 255));
    CHECK(winter.rgb[255] == rgb(0, 255, 128));

    const ColourLut warm = builtinLut("warm"), cool = builtinLut("cool");
    CHECK(warm.rgb[0] == rgb(128, 0, 0));
    CHECK(warm.rgb[255] == rgb(255, 255, 0));
    CHECK(cool.rgb[0] == rgb(0, 0, 128));
    CHECK(cool.rgb[255] == rgb(0, 255, 255));
    for (int i = 0; i < 256; ++i) {
        CHECK(warm.rgb[i][2] == 0);
        CHECK(cool.rgb[i][0] == 0);
        // Mirror images of each other.
        CHECK(cool.rgb[i] == rgb(0, warm.rgb[i][1], warm.rgb[i][0]));
    }
    // Every channel of hot / warm / cool rises monotonically (brighter = stronger).
    for (const ColourLut* lut : {&hot, &warm, &cool})
        for (int i = 1; i < 256; ++i)
            for (int c = 0; c < 3; ++c) CHECK(lut->rgb[i][c] >= lut->rgb[i - 1][c]);
}

TEST_CASE("embedded MRIcron tables equal the installed files", "[lut]") {
    const std::pair<const char*, const char*> pairs[] = {
        {"nih", "NIH.lut"}, {"redyell", "5redyell.lut"}, {"bluegrn", "6bluegrn.lut"}};
    for (const auto& [name, file] : pairs) {
        const std::string path = kLutDir + "/" + file;
        if (!fs::exists(path)) {
            WARN(path << " not installed; comparison skipped");
            continue;
        }
        const std::string raw = readBytes(path);
        REQUIRE(raw.size() == 768);
        const ColourLut lut = builtinLut(name);
        for (size_t i = 0; i < 256; ++i) CHECK(lut.rgb[i] == rawEntry(raw, i));
    }
    // Independent of the filesystem: NIH begins black, rises through blue.
    const ColourLut nih = builtinLut("nih");
    CHECK(nih.rgb[0] == rgb(0, 0, 0));
    CHECK(nih.rgb[1] == rgb(5, 0, 11));
}

TEST_CASE("every installed MRIcron .lut file loads", "[lut]") {
    if (!fs::is_directory(kLutDir)) {
        WARN(kLutDir << " not installed; skipped");
        return;
    }
    int binary = 0, text = 0;
    for (const auto& entry : fs::directory_iterator(kLutDir)) {
        if (entry.path().extension() != ".lut") continue;
        const std::string path = entry.path().string();
        INFO(path);
        ColourLut lut;
        REQUIRE_NOTHROW(lut = readLutFile(path));
        CHECK(lut.name == entry.path().stem().string());
        CHECK(resolveLut(path).rgb == lut.rgb);
        const std::string raw = readBytes(path);
        if (raw.size() == 768 || raw.size() == 800) {
            ++binary;
            for (size_t i = 0; i < 256; ++i) CHECK(lut.rgb[i] == rawEntry(raw, i));
        } else {
            ++text;
        }
    }
    CHECK(binary >= 30);
    CHECK(text >= 3);  // blue_otto, overlay_classic, red_otto ("S<TAB>index<TAB>R<TAB>G<TAB>B", CRLF)

    const std::string nihPath = kLutDir + "/NIH.lut";
    if (fs::exists(nihPath)) {
        const std::string raw = readBytes(nihPath);
        const ColourLut nih = readLutFile(nihPath);
        CHECK(nih.rgb[0] == rgb(0, 0, 0));
        CHECK(nih.rgb[255] == rgb(static_cast<uint8_t>(raw[255]), static_cast<uint8_t>(raw[511]),
                                  static_cast<uint8_t>(raw[767])));
    }
    const std::string otto = kLutDir + "/blue_otto.lut";
    if (fs::exists(otto)) {
        const ColourLut b = readLutFile(otto);
        CHECK(b.rgb[0] == rgb(0, 0, 0));
        CHECK(b.rgb[1] == rgb(0, 0, 128));
        CHECK(b.rgb[255] == rgb(220, 255, 255));
    }
}

TEST_CASE("resolveLut finds MRIcron tables by name", "[lut]") {
    if (!fs::exists(kLutDir + "/NIH_fire.lut")) {
        WARN("mricron-data not installed; skipped");
        return;
    }
    const ColourLut fire = readLutFile(kLutDir + "/NIH_fire.lut");
    CHECK(resolveLut("NIH_fire").rgb == fire.rgb);
    CHECK(resolveLut("nih_FIRE").rgb == fire.rgb);  // case-insensitive match in the directory
    CHECK(resolveLut("spectrum").rgb == readLutFile(kLutDir + "/spectrum.lut").rgb);
    // A built-in name wins over a file of a similar name.
    CHECK(resolveLut("NIH").name == "nih");

    const Error e = catchAs<Error>([] { resolveLut("no_such_table"); });
    CHECK_THAT(e.what(), Catch::Contains("no_such_table") && Catch::Contains("gray") && Catch::Contains("winter"));
    // Paths go to the reader, which reports the missing file.
    CHECK_THROWS_AS(resolveLut("/nonexistent/dir/x.lut"), IoError);
    CHECK_THROWS_AS(resolveLut("missing.lut"), IoError);
}

TEST_CASE("text LUTs in both layouts, binary 800", "[lut]") {
    const std::string dir = scratch("layouts");
    auto colour = [](int i) { return rgb(i, 255 - i, (i * 7) % 256); };
    auto check = [&](const ColourLut& lut) {
        for (int i = 0; i < 256; ++i) {
            INFO("entry " << i);
            CHECK(lut.rgb[i] == colour(i));
        }
    };
    auto rgbLine = [&](int i, const char* sep) {
        const Rgb c = colour(i);
        return std::to_string(c[0]) + sep + std::to_string(c[1]) + sep + std::to_string(c[2]);
    };

    SECTION("R G B, tab separated, with a header") {
        const std::string p = writeFile(dir, "rgb.lut", textLut("Red\tGreen\tBlue", 256, [&](int i) {
                                             return rgbLine(i, "\t");
                                         }));
        const ColourLut lut = readLutFile(p);
        CHECK(lut.name == "rgb");
        check(lut);
        check(resolveLut(p));
    }
    SECTION("R G B, space separated, no header, blank lines, no final newline") {
        std::string s = "\n" + textLut("", 256, [&](int i) { return rgbLine(i, "  "); });
        s.pop_back();
        check(readLutFile(writeFile(dir, "rgb2.txt", s)));
    }
    SECTION("index R G B, space separated, CRLF, with a header") {
        check(readLutFile(writeFile(dir, "irgb.lut", textLut("Index Red Green Blue", 256, [&](int i) {
                                                       return std::to_string(i) + " " + rgbLine(i, " ");
                                                   }, "\r\n"))));
    }
    SECTION("index R G B, tab separated, no header") {
        check(readLutFile(writeFile(dir, "irgb2.lut", textLut("", 256, [&](int i) {
                                                        return std::to_string(i) + "\t" + rgbLine(i, "\t");
                                                    }))));
    }
    SECTION("binary 768 and 800") {
        std::string planar(768, '\0');
        for (int i = 0; i < 256; ++i)
            for (int c = 0; c < 3; ++c) planar[c * 256 + i] = static_cast<char>(colour(i)[c]);
        check(readLutFile(writeFile(dir, "b768.lut", planar)));
        std::string header = "ICOL";
        header.resize(32, '\x01');
        check(readLutFile(writeFile(dir, "b800.lut", header + planar)));
    }
}

TEST_CASE("bad LUT files are refused with the file, line or size, and value", "[lut]") {
    const std::string dir = scratch("bad");
    auto good = [](int i) { return std::to_string(i) + " " + std::to_string(i) + " " + std::to_string(i); };

    SECTION("binary of the wrong size") {
        const std::string p = writeFile(dir, "short.lut", std::string(500, '\0'));
        const FormatError e = catchAs<FormatError>([&] { readLutFile(p); });
        CHECK(e.file() == p);
        CHECK(e.field() == "size");
        CHECK(e.value() == "500 bytes");
        const std::string p2 = writeFile(dir, "long.lut", std::string(769, '\x7f'));
        CHECK(catchAs<FormatError>([&] { readLutFile(p2); }).value() == "769 bytes");
        const std::string p3 = writeFile(dir, "empty.lut", "");
        CHECK(catchAs<FormatError>([&] { readLutFile(p3); }).value() == "0 bytes");
    }
    SECTION("a value of 300") {
        const std::string p = writeFile(dir, "v300.lut", textLut("R G B", 256, [&](int i) {
                                             return i == 10 ? std::string("1 300 2") : good(i);
                                         }));
        const FormatError e = catchAs<FormatError>([&] { readLutFile(p); });
        CHECK(e.file() == p);
        CHECK(e.field() == "line 12");  // header is line 1, entry 10 line 12
        CHECK(e.value() == "300");
        CHECK_THAT(e.what(), Catch::Contains("0..255"));
    }
    SECTION("a negative value, a fraction") {
        const std::string p = writeFile(dir, "neg.lut", textLut("", 256, [&](int i) {
                                             return i == 3 ? std::string("-1 0 0") : good(i);
                                         }));
        const FormatError e = catchAs<FormatError>([&] { readLutFile(p); });
        CHECK(e.field() == "line 4");
        CHECK(e.value() == "-1");
        const std::string p2 = writeFile(dir, "frac.lut", textLut("", 256, [&](int i) {
                                              return i == 0 ? std::string("0 0.5 0") : good(i);
                                          }));
        CHECK(catchAs<FormatError>([&] { readLutFile(p2); }).value() == "0.5");
    }
    SECTION("a non-number") {
        const std::string p = writeFile(dir, "word.lut", textLut("", 256, [&](int i) {
                                             return i == 100 ? std::string("10\tabc\t30") : good(i);
                                         }));
        const FormatError e = catchAs<FormatError>([&] { readLutFile(p); });
        CHECK(e.field() == "line 101");
        CHECK(e.value() == "abc");
        // A word where a number belongs, in the first column.
        const std::string p2 = writeFile(dir, "word2.lut", textLut("", 256, [&](int i) {
                                              return i == 5 ? std::string("x 1 2") : good(i);
                                          }));
        const FormatError e2 = catchAs<FormatError>([&] { readLutFile(p2); });
        CHECK(e2.field() == "line 6");
        CHECK(e2.value() == "x");
    }
    SECTION("255 lines, 257 lines") {
        const std::string p = writeFile(dir, "l255.lut", textLut("R G B", 255, good));
        const FormatError e = catchAs<FormatError>([&] { readLutFile(p); });
        CHECK(e.file() == p);
        CHECK(e.value() == "255");
        CHECK_THAT(e.what(), Catch::Contains("256"));
        const std::string p2 = writeFile(dir, "l257.lut", textLut("", 257, [](int i) {
                                              return std::to_string(i % 256) + " 0 0";
                                          }));
        CHECK(catchAs<FormatError>([&] { readLutFile(p2); }).field() == "line 257");
    }
    SECTION("mixed layouts, wrong index, two headers") {
        const std::string p = writeFile(dir, "mixed.lut", textLut("", 256, [&](int i) {
                                             return i == 7 ? std::string("7 7 7 7") : good(i);
                                         }));
        CHECK(catchAs<FormatError>([&] { readLutFile(p); }).field() == "line 8");
        const std::string p2 = writeFile(dir, "index.lut", textLut("", 256, [&](int i) {
                                              return std::to_string(i == 9 ? 10 : i) + " 1 2 3";
                                          }));
        const FormatError e2 = catchAs<FormatError>([&] { readLutFile(p2); });
        CHECK(e2.field() == "line 10");
        CHECK(e2.value() == "10");
        const std::string p3 = writeFile(dir, "hdr.lut", textLut("R G B\nred green blue", 256, good));
        const FormatError e3 = catchAs<FormatError>([&] { readLutFile(p3); });
        CHECK(e3.field() == "line 2");
    }
    SECTION("missing file, directory") {
        CHECK_THROWS_AS(readLutFile(dir + "/absent.lut"), IoError);
        CHECK_THROWS_AS(readLutFile(dir), IoError);
    }
}

// --------------------------------------------------------------------------
// Transfer functions
// --------------------------------------------------------------------------

namespace {

void checkValid(const OpacityTf& tf) {
    INFO(tf.description);
    REQUIRE(tf.table.size() == static_cast<size_t>(kTfSize));
    for (float v : tf.table) {
        CHECK(std::isfinite(v));
        CHECK(v >= 0.0f);
        CHECK(v <= 1.0f);
    }
    CHECK(!tf.description.empty());
}

double x(int i) { return static_cast<double>(i) / (kTfSize - 1); }

}  // namespace

TEST_CASE("gaussian table: closed form, exact zero tails", "[tf]") {
    const double mu = 128.0 / 255.0, sigma = 32.0 / 255.0, peak = 0.8;
    const OpacityTf tf = gaussianTf(mu, sigma, peak);
    checkValid(tf);
    CHECK(std::abs(tf.table[128] - peak) < 1e-6);
    CHECK(std::abs(tf.table[96] - peak * std::exp(-0.5)) < 1e-6);
    CHECK(std::abs(tf.table[160] - peak * std::exp(-0.5)) < 1e-6);
    CHECK(std::abs(tf.table[64] - peak * std::exp(-2.0)) < 1e-6);
    int zeros = 0;
    for (int i = 0; i < kTfSize; ++i) {
        const double v = peak * std::exp(-(x(i) - mu) * (x(i) - mu) / (2 * sigma * sigma));
        INFO("entry " << i);
        if (v < peak / 255.0) {
            CHECK(tf.table[i] == 0.0f);
            ++zeros;
        } else {
            CHECK(std::abs(tf.table[i] - v) < 1e-6);
        }
    }
    CHECK(zeros > 40);  // both tails beyond sigma * sqrt(2 ln 255) = 3.33 sigma = 107 entries

    CHECK_THROWS_AS(gaussianTf(0.5, 0.0, 1.0), FormatError);
    CHECK_THROWS_AS(gaussianTf(0.5, -0.1, 1.0), FormatError);
    CHECK_THROWS_AS(gaussianTf(0.5, 0.1, 1.5), FormatError);
    CHECK_THROWS_AS(gaussianTf(std::nan(""), 0.1, 1.0), FormatError);
    // A zero peak is all transparent.
    const OpacityTf none = gaussianTf(0.5, 0.1, 0.0);
    CHECK(std::all_of(none.table.begin(), none.table.end(), [](float v) { return v == 0.0f; }));
}

TEST_CASE("piecewise table: linear between points, zero outside", "[tf]") {
    const OpacityTf tf = piecewiseTf({{0.2, 0.0}, {0.6, 1.0}, {0.8, 0.5}});
    checkValid(tf);
    CHECK(tf.table[51] == 0.0f);                           // x = 0.2, the first point
    CHECK(std::abs(tf.table[102] - 0.5) < 1e-6);           // x = 0.4, midway up
    CHECK(std::abs(tf.table[153] - 1.0) < 1e-6);           // x = 0.6, the middle point
    CHECK(std::abs(tf.table[178] - (1.0 - 0.5 * (x(178) - 0.6) / 0.2)) < 1e-6);
    CHECK(std::abs(tf.table[204] - 0.5) < 1e-6);           // x = 0.8, the last point
    for (int i = 0; i <= 51; ++i) CHECK(tf.table[i] == 0.0f);
    for (int i = 205; i < kTfSize; ++i) CHECK(tf.table[i] == 0.0f);
    for (int i = 52; i <= 204; ++i) CHECK(tf.table[i] > 0.0f);

    // A non-zero first point keeps its value at that entry.
    const OpacityTf step = piecewiseTf({{0.2, 0.5}, {1.0, 0.5}});
    CHECK(step.table[50] == 0.0f);
    CHECK(std::abs(step.table[51] - 0.5) < 1e-6);
    CHECK(std::abs(step.table[255] - 0.5) < 1e-6);

    CHECK_THROWS_AS(piecewiseTf({{0.5, 0.5}}), FormatError);
    CHECK_THROWS_AS(piecewiseTf({{0.5, 0.5}, {0.4, 0.5}}), FormatError);
    CHECK_THROWS_AS(piecewiseTf({{0.5, 0.5}, {0.5, 0.6}}), FormatError);
    CHECK_THROWS_AS(piecewiseTf({{-0.1, 0.5}, {0.5, 0.6}}), FormatError);
    CHECK_THROWS_AS(piecewiseTf({{0.1, 0.5}, {1.1, 0.6}}), FormatError);
    CHECK_THROWS_AS(piecewiseTf({{0.1, 0.5}, {0.9, 1.01}}), FormatError);
    CHECK_THROWS_AS(piecewiseTf({{0.1, -0.5}, {0.9, 1.0}}), FormatError);
}

TEST_CASE("presets are valid tables with their documented shapes", "[tf]") {
    for (const char* name : {"skin", "brain", "translucent", "seed"}) {
        checkValid(presetTf(name));
        CHECK(parseTf(name).table == presetTf(name).table);
    }
    CHECK(parseTf("BRAIN").table == presetTf("brain").table);

    const OpacityTf skin = presetTf("skin");
    CHECK(skin.table[0] == 0.0f);
    for (int i = 64; i < kTfSize; ++i) CHECK(std::abs(skin.table[i] - 0.9f) < 1e-6);

    const OpacityTf brain = presetTf("brain");
    for (int i = 0; x(i) <= 0.35; ++i) CHECK(brain.table[i] == 0.0f);
    CHECK(std::abs(brain.table[153] - 0.6) < 1e-6);  // x = 0.6
    CHECK(std::abs(brain.table[255] - 0.8) < 1e-6);

    const OpacityTf tr = presetTf("translucent");
    for (int i = 0; i <= 51; ++i) CHECK(tr.table[i] == 0.0f);  // x <= 0.2
    CHECK(std::abs(tr.table[153] - 0.125) < 1e-6);             // x = 0.6, halfway
    CHECK(std::abs(tr.table[255] - 0.25) < 1e-6);

    CHECK(presetTf("seed").table == gaussianTf(0.5, 0.15, 1.0).table);

    const Error e = catchAs<Error>([] { presetTf("bone"); });
    CHECK_THAT(e.what(), Catch::Contains("bone") && Catch::Contains("translucent"));
}

TEST_CASE("parseTf grammar", "[tf]") {
    CHECK(parseTf("gauss:0.4,0.1").table == gaussianTf(0.4, 0.1, 1.0).table);
    CHECK(parseTf("gauss:0.4,0.1,0.5").table == gaussianTf(0.4, 0.1, 0.5).table);
    CHECK(parseTf(" gauss: 0.4 , 0.1 ").table == gaussianTf(0.4, 0.1, 1.0).table);
    CHECK(parseTf("0.2:0,0.6:1,0.8:0.5").table == piecewiseTf({{0.2, 0.0}, {0.6, 1.0}, {0.8, 0.5}}).table);
    CHECK(parseTf("0:0, 1:1").table == piecewiseTf({{0.0, 0.0}, {1.0, 1.0}}).table);

    struct Bad {
        const char* spec;
        const char* part;
    };
    const Bad bad[] = {
        {"", "empty"},
        {"bone", "preset"},
        {"gauss:0.5", "gauss:MU,SIGMA"},
        {"gauss:0.5,0.1,1,2", "0.5,0.1,1,2"},
        {"gauss:0.5,abc", "abc"},
        {"gauss:0.5,-1", "sigma"},
        {"gauss:0.5,0.1,2", "peak"},
        {"gauss:nan,0.1", "nan"},
        {"0.2:0", "points"},
        {"0.2:0,zz", "zz"},
        {"0.2:0,0.5", "0.5"},
        {"0.2:0,0.5:1:2", "0.5:1:2"},
        {"0.5:0,0.2:1", "0.2:1"},
        {"0:0,1:2", "1:2"},
        {"0:0,1.5:1", "1.5:1"},
        {"0:0,,1:1", "point 2"},
    };
    for (const Bad& b : bad) {
        INFO("spec '" << b.spec << "'");
        const FormatError e = catchAs<FormatError>([&] { parseTf(b.spec); });
        CHECK_THAT(e.what(), Catch::Contains(std::string("'") + b.spec + "'") && Catch::Contains(b.part));
    }
}

TEST_CASE("EmptySpaceTable agrees with brute force on every range", "[tf]") {
    auto bruteAllZero = [](const OpacityTf& tf, int lo, int hi) {
        if (lo > hi) return true;
        for (int i = lo; i <= hi; ++i)
            if (tf.table[std::clamp(i, 0, kTfSize - 1)] != 0.0f) return false;
        return true;
    };
    std::vector<OpacityTf> tables = {presetTf("skin"), presetTf("brain"), presetTf("translucent"),
                                     presetTf("seed"), gaussianTf(0.1, 0.02, 0.7)};
    std::mt19937 rng(20240611);
    for (int t = 0; t < 8; ++t) {
        OpacityTf tf;
        tf.description = "random " + std::to_string(t);
        tf.table.assign(kTfSize, 0.0f);
        // Non-zero runs separated by zero islands of random length.
        int i = 0;
        bool on = (t % 2) == 0;
        while (i < kTfSize) {
            const int run = std::uniform_int_distribution<int>(1, 40)(rng);
            for (int k = 0; k < run && i < kTfSize; ++k, ++i)
                tf.table[i] = on ? std::uniform_real_distribution<float>(1e-6f, 1.0f)(rng) : 0.0f;
            on = !on;
        }
        tables.push_back(tf);
    }
    OpacityTf empty;
    empty.description = "all zero";
    empty.table.assign(kTfSize, 0.0f);
    tables.push_back(empty);

    for (const OpacityTf& tf : tables) {
        INFO(tf.description);
        const EmptySpaceTable est(tf);
        REQUIRE(est.prefix.size() == static_cast<size_t>(kTfSize + 1));
        CHECK(est.prefix[0] == 0);
        int mismatches = 0;
        for (int lo = -3; lo < kTfSize + 3; ++lo)
            for (int hi = -3; hi < kTfSize + 3; ++hi)
                if (est.allZero(lo, hi) != bruteAllZero(tf, lo, hi)) ++mismatches;
        CHECK(mismatches == 0);
    }

    OpacityTf wrong;
    wrong.description = "short";
    wrong.table.assign(10, 0.0f);
    CHECK_THROWS_AS(EmptySpaceTable(wrong), Error);
}

TEST_CASE("a range found empty has no visible sample within it", "[tf]") {
    // The renderer tests a brick's [min, max] normalised range through tableIndex;
    // since sampling uses the same nearest entry, any value inside is transparent.
    const OpacityTf tf = presetTf("brain");
    const EmptySpaceTable est(tf);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-0.2f, 1.2f);
    int skipped = 0;
    for (int trial = 0; trial < 2000; ++trial) {
        float a = u(rng), b = u(rng);
        if (a > b) std::swap(a, b);
        if (!est.allZero(shared::tableIndex(a), shared::tableIndex(b))) continue;
        ++skipped;
        for (int k = 0; k <= 20; ++k) {
            const float v = a + (b - a) * static_cast<float>(k) / 20.0f;
            CHECK(tf.table[shared::tableIndex(v)] == 0.0f);
        }
    }
    CHECK(skipped > 100);
}
