// boldcast render --annotate: the bar, ticks and letters where the layout puts them, the
// bar's ends the tables' end colours, the motion strip's bars, cursor and censor line;
// prep's record of the events it was given.

#include <OpenImageIO/imageio.h>

#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "boldcast/annotation.h"
#include "boldcast/bcv.h"
#include "boldcast/json.h"
#include "boldcast/view.h"
#include "run_command.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

test::CommandResult run(const std::vector<std::string>& args, const std::string& scratch) {
    return test::runCommand(BOLDCAST_EXE, args, scratch);
}

// A head-sized scene: a structural ball with activity of both signs, 4 steps of TR 2.5 s;
// with `motion`, prep's motion record and the steps it censored; with `inference`, prep's inference record.
void writeScene(const std::string& path, const Json& motion = Json(), const std::vector<int64_t>& censored = {},
                const Json& inference = Json()) {
    Grid g;
    g.dims = {24, 24, 20};
    g.indexToWorld = {{{-2, 0, 0, 23}, {0, 2, 0, -23}, {0, 0, 2, -19}, {0, 0, 0, 1}}};  // LAS: x runs right to left
    FloatVolume s(g);
    for (int64_t k = 0; k < 20; ++k)
        for (int64_t j = 0; j < 24; ++j)
            for (int64_t i = 0; i < 24; ++i) {
                const double r = std::hypot(double(i) - 11.5, double(j) - 11.5, (double(k) - 9.5) * 1.2);
                s.at(i, j, k) = r < 10 ? static_cast<float>(300 + 20 * (i % 3)) : 0.0f;
            }
    BcvWriteOptions o;
    o.brickSize = 8;
    BcvWriter w(path, o);
    w.setStructural(s);
    w.beginActivity(g, 4, 2.5);
    for (int t = 0; t < 4; ++t) {
        FloatVolume a(g);
        a.at(8, 12, 10) = 5.0f;
        a.at(15, 12, 10) = -4.0f;
        w.addStep(a.voxels.data(), 2.5 * t);
    }
    Json extra = Json::object();
    Json act = Json::object();
    act.set("units", "z");
    act.set("default_threshold", 2.0);
    if (!censored.empty()) act.set("censored", Json::arrayOf(censored));
    if (!inference.isNull()) act.set("inference", inference);
    extra.set("activity", act);
    if (!motion.isNull()) extra.set("motion", motion);
    Json display = Json::object();
    display.set("window", Json::arrayOf(std::vector<double>{0, 400}));
    extra.set("display", display);
    w.finish(extra);
}

struct Image {
    int width = 0, height = 0, channels = 0;
    std::vector<float> px;  // as OpenImageIO reads it: premultiplied, 0..1
    const float* at(int x, int y) const { return &px[(static_cast<size_t>(y) * width + x) * static_cast<size_t>(channels)]; }
};

Image readImage(const std::string& path) {
    Image im;
    auto in = OIIO::ImageInput::open(path);
    REQUIRE(in);
    im.width = in->spec().width;
    im.height = in->spec().height;
    im.channels = in->spec().nchannels;
    im.px.resize(static_cast<size_t>(im.width) * im.height * im.channels);
    REQUIRE(in->read_image(0, 0, 0, im.channels, OIIO::TypeDesc::FLOAT, im.px.data()));
    return im;
}

// The pixel equals the table entry's colour, opaque (8-bit: exactly; float: to float rounding).
void checkColour(const Image& im, int x, int y, const ColourLut& lut, int entry, double tolerance) {
    const float* p = im.at(x, y);
    INFO("pixel (" << x << ", " << y << "), entry " << entry << " of " << lut.name);
    for (size_t c = 0; c < 3; ++c) CHECK(p[c] == Approx(lut.rgb[static_cast<size_t>(entry)][c] / 255.0).margin(tolerance));
    CHECK(p[3] == Approx(1.0).margin(tolerance));
}

}  // namespace

TEST_CASE("cli: render --annotate puts the bar, its ticks and the letters where the layout says", "[cli][render][annotation]") {
    const std::string dir = test::scratchDir("cli-annotate");
    const std::string bcvPath = dir + "/scene.bcv";
    writeScene(bcvPath);
    const auto file = BcvFile::open(bcvPath);
    RenderSettings s;
    s.width = 240;
    s.height = 200;
    s.time = 2;
    s.camera.azimuthDeg = 20;
    s.camera.elevationDeg = 15;
    const RenderSettings r = resolveSettings(*file, s);
    const AnnotationLayout l = annotationLayout(*file, r);
    REQUIRE(l.bar.shown);
    const std::vector<std::string> scene = {"--size", "240x200", "--time", "2", "--azimuth", "20", "--elevation", "15"};
    const auto render = [&](const std::string& out, bool annotate) {
        std::vector<std::string> args = {"render", bcvPath, "-o", dir + "/" + out};
        args.insert(args.end(), scene.begin(), scene.end());
        if (annotate) args.push_back("--annotate");
        const test::CommandResult res = run(args, dir);
        INFO(res.err);
        REQUIRE(res.code == 0);
        return readImage(dir + "/" + out);
    };
    const Image plain = render("plain.png", false), annotated = render("annotated.png", true);
    REQUIRE(annotated.width == 240);
    REQUIRE(annotated.height == 200);
    const ColourBarLayout& b = l.bar;
    const int bx = static_cast<int>(b.rect.x + b.rect.w / 2), top = static_cast<int>(b.rect.y),
              bottom = static_cast<int>(b.rect.y + b.rect.h) - 1;
    // The bar's ends: the positive map's top at the top, the negative map's top at the bottom;
    // the thresholds' rows the maps' first entries.
    checkColour(annotated, bx, top, r.posLut, 255, 0.0);
    checkColour(annotated, bx, bottom, r.negLut, 255, 0.0);
    checkColour(annotated, bx, top + b.positiveRows - 1, r.posLut, 0, 0.0);
    checkColour(annotated, bx, top + b.positiveRows + b.neutralRows, r.negLut, 0, 0.0);
    // Each tick a row of the frame's grey just left of the bar, at its row.
    for (const BarTick& t : b.ticks) {
        const float* p = annotated.at(static_cast<int>(b.rect.x) - 2, static_cast<int>(std::floor(t.y)));
        CHECK(p[0] == Approx(200 / 255.0));
        CHECK(p[3] == Approx(1.0));
    }
    // Every letter drawn in yellow about its place (where the plain image has none).
    REQUIRE(l.letters.size() >= 4);
    const float size = std::round(1.3f * annotationMetrics(240, 200).fontSize);
    for (const OrientationLetter& o : l.letters) {
        INFO("letter " << o.text << " at (" << o.x << ", " << o.y << ")");
        int yellow = 0, plainYellow = 0;
        const float halfWidth = size * 0.6f * static_cast<float>(o.text.size());
        for (int y = static_cast<int>(o.y - size / 2); y <= static_cast<int>(o.y + size / 2); ++y)
            for (int x = static_cast<int>(o.x - halfWidth); x <= static_cast<int>(o.x + halfWidth); ++x) {
                if (x < 0 || y < 0 || x >= 240 || y >= 200) continue;
                // Yellow at any coverage of the glyph's edge: red and green well above blue.
                const auto isYellow = [](const float* p) { return p[0] - p[2] > 0.2f && p[1] - p[2] > 0.2f; };
                yellow += isYellow(annotated.at(x, y));
                plainYellow += isYellow(plain.at(x, y));
            }
        CHECK(yellow > 8);
        CHECK(plainYellow == 0);
    }
    // The volume itself is the same picture: the centre, away from every annotation, is unchanged.
    for (int y = 70; y < 130; ++y)
        for (int x = 80; x < 140; ++x)
            for (int c = 0; c < 4; ++c) REQUIRE(annotated.at(x, y)[c] == plain.at(x, y)[c]);

    SECTION("an EXR gets the same annotations in float") {
        std::vector<std::string> args = {"render", bcvPath, "-o", dir + "/annotated.exr", "--annotate"};
        args.insert(args.end(), scene.begin(), scene.end());
        REQUIRE(run(args, dir).code == 0);
        const Image exr = readImage(dir + "/annotated.exr");
        checkColour(exr, bx, top, r.posLut, 255, 1e-6);
        checkColour(exr, bx, bottom, r.negLut, 255, 1e-6);
    }
    SECTION("a contact sheet: the tiles in a frame with one bar") {
        std::vector<std::string> args = {"render", bcvPath, "-o", dir + "/sheet.png", "--size", "120x100", "--frames", "4",
                                         "--time-step", "1", "--contact-sheet", "--annotate"};
        REQUIRE(run(args, dir).code == 0);
        std::vector<RenderSettings> tiles;
        for (int t = 0; t < 4; ++t) {
            RenderSettings st;
            st.width = 120;
            st.height = 100;
            st.time = t;
            tiles.push_back(resolveSettings(*file, st));
        }
        const SheetLayout sheet = contactSheetLayout(*file, tiles, 2, false);
        const Image im = readImage(dir + "/sheet.png");
        CHECK(im.width == sheet.width);
        CHECK(im.height == sheet.height);
        CHECK(sheet.width > 240);
        REQUIRE(sheet.layout.bar.shown);
        const ColourBarLayout& sb = sheet.layout.bar;
        const int sx = static_cast<int>(sb.rect.x + sb.rect.w / 2);
        checkColour(im, sx, static_cast<int>(sb.rect.y), tiles[0].posLut, 255, 0.0);
        checkColour(im, sx, static_cast<int>(sb.rect.y + sb.rect.h) - 1, tiles[0].negLut, 255, 0.0);
        CHECK(sb.rect.x >= static_cast<float>(sheet.tilesX + 240));  // beside the tiles, not over them
        // Each tile's time stamp, at its top left.
        int stamps = 0;
        for (const AnnotationText& t : sheet.layout.texts)
            if (t.text.rfind("t = ", 0) == 0) {
                ++stamps;
                CHECK(t.x >= static_cast<float>(sheet.tilesX));
                CHECK(t.y >= static_cast<float>(sheet.tilesY));
            }
        CHECK(stamps == 4);
    }
}

TEST_CASE("cli: render --annotate draws the inference legend's lines in their box, and nothing there for a file without the record",
          "[cli][render][annotation]") {
    const std::string dir = test::scratchDir("cli-annotate-inference");
    Json record = Json::object();
    record.set("method", "cluster");
    record.set("legend", "|t|>3.10 p<0.0025 df113, cluster p<0.05 (>=23 vox, 1000 perm), AR(1)");
    writeScene(dir + "/with.bcv", Json(), {}, record);
    writeScene(dir + "/without.bcv");
    const auto file = BcvFile::open(dir + "/with.bcv");
    RenderSettings s;
    s.width = s.height = 320;
    const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, s));
    REQUIRE(l.bar.inference.size() >= 2);
    const auto render = [&](const std::string& in, const std::string& out) {
        const test::CommandResult res = run({"render", dir + "/" + in, "-o", dir + "/" + out, "--size", "320x320", "--annotate"}, dir);
        INFO(res.err);
        REQUIRE(res.code == 0);
        return readImage(dir + "/" + out);
    };
    const Image with = render("with.bcv", "with.png"), without = render("without.bcv", "without.png");
    // Each line's band of the box gets its glyphs (and their shadows); everything else is the
    // picture the file without the record gets, pixel for pixel.
    const PixelRect& r = l.bar.inferenceRect;
    const float lineStep = 1.25f * l.bar.inferenceSize;
    const auto differs = [&](int x, int y) {
        for (int c = 0; c < 4; ++c)
            if (with.at(x, y)[c] != without.at(x, y)[c]) return true;
        return false;
    };
    for (size_t i = 0; i < l.bar.inference.size(); ++i) {
        INFO("line " << i << ": " << l.bar.inference[i]);
        int drawn = 0;
        const int y0 = static_cast<int>(r.y + lineStep * static_cast<float>(i));
        for (int y = y0; y < y0 + static_cast<int>(l.bar.inferenceSize); ++y)
            for (int x = static_cast<int>(r.x) - 4; x < static_cast<int>(r.x + r.w); ++x) {
                const float* p = with.at(x, y);
                drawn += differs(x, y) && p[0] > 0.8f && p[1] > 0.8f && p[2] > 0.8f;  // white glyph pixels
            }
        CHECK(drawn > 10);
    }
    // The drawing's font is not the layout's estimate: a few pixels' slack around the box.
    int outside = 0;
    for (int y = 0; y < 320; ++y)
        for (int x = 0; x < 320; ++x) {
            const float fx = static_cast<float>(x), fy = static_cast<float>(y);
            const bool near = fx >= r.x - 2 * l.bar.inferenceSize && fx <= r.x + r.w + 2 && fy >= r.y - 3 && fy <= r.y + r.h + 3;
            outside += !near && differs(x, y);
        }
    CHECK(outside == 0);
}

TEST_CASE("cli: render --annotate draws the motion strip's bars, cursor and censor line where the layout says",
          "[cli][render][annotation]") {
    const std::string dir = test::scratchDir("cli-annotate-motion");
    const std::string bcvPath = dir + "/scene.bcv";
    Json motion = Json::object();
    motion.set("framewise_displacement", Json::arrayOf(std::vector<double>{0.0, 0.4, 1.5, 0.2}));
    motion.set("fd_censor_mm", 0.5);
    writeScene(bcvPath, motion, {2});
    const auto file = BcvFile::open(bcvPath);
    const auto render = [&](int step) {
        const std::string out = dir + "/step" + std::to_string(step) + ".png";
        const test::CommandResult res = run({"render", bcvPath, "-o", out, "--size", "240x200", "--time", std::to_string(step), "--annotate"}, dir);
        INFO(res.err);
        REQUIRE(res.code == 0);
        return readImage(out);
    };
    RenderSettings s;
    s.width = 240;
    s.height = 200;
    s.time = 1;
    const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, s));
    const MotionStripLayout& ms = l.motion;
    REQUIRE(ms.shown);
    REQUIRE(ms.bars.size() == 4);
    const Image at1 = render(1), at3 = render(3);
    // Each bar's inside is its fill's colour, opaque: step 2's (censored) differs from step 1's.
    const auto colourOf = [&](const PixelRect& r) {
        for (const AnnotationFill& f : l.fills)
            if (f.rect.x == r.x && f.rect.y == r.y && f.rect.w == r.w && f.rect.h == r.h) return f.colour;
        FAIL("no fill for the bar at x " << r.x);
        return Rgba8{};
    };
    for (const size_t step : {size_t(1), size_t(2)}) {
        const PixelRect& r = ms.bars[step].rect;
        const Rgba8 c = colourOf(r);
        const int x = static_cast<int>(r.x + r.w / 2), y = static_cast<int>(std::lround(r.y + r.h)) - 2;
        INFO("step " << step << " at (" << x << ", " << y << ")");
        for (size_t k = 0; k < 3; ++k) CHECK(at1.at(x, y)[k] == Approx(c[k] / 255.0).margin(1e-6));
        CHECK(at1.at(x, y)[3] == Approx(1.0));
    }
    CHECK(colourOf(ms.bars[1].rect) != colourOf(ms.bars[2].rect));
    // The censor line across the chart, over step 0's empty column too.
    REQUIRE(ms.hasCensorLine);
    const Rgba8 line = colourOf({ms.rect.x, ms.censorY, ms.rect.w, 1});
    const int lineX = static_cast<int>(ms.bars[0].rect.x + ms.bars[0].rect.w / 2);
    for (size_t k = 0; k < 3; ++k) CHECK(at1.at(lineX, static_cast<int>(ms.censorY))[k] == Approx(line[k] / 255.0).margin(1e-6));
    // The cursor lights step 1's column above its bar at step 1, not at step 3.
    const int cx = static_cast<int>(ms.cursor.x + ms.cursor.w / 2), cy = static_cast<int>(ms.rect.y) + 1;
    REQUIRE(cy < static_cast<int>(std::lround(ms.bars[1].rect.y)));
    REQUIRE(cy != static_cast<int>(ms.censorY));
    CHECK(at1.at(cx, cy)[0] > at3.at(cx, cy)[0] + 0.1f);
    const int cx3 = static_cast<int>(ms.bars[3].rect.x + ms.bars[3].rect.w / 2);
    CHECK(at3.at(cx3, cy)[0] > at1.at(cx3, cy)[0] + 0.1f);
}

TEST_CASE("cli: prep records the events in the .bcv, onsets from the first kept volume", "[cli][prep][annotation]") {
    const std::string dir = test::scratchDir("cli-prep-events");
    REQUIRE(run({"simulate", "-o", dir + "/sim", "--structural", "analytic"}, dir).code == 0);
    const test::CommandResult p = run({"prep", "--func", dir + "/sim/func.nii.gz", "--events", dir + "/sim/events.tsv", "-o",
                                       dir + "/run.bcv", "--skip-volumes", "3", "--quiet"},
                                      dir);
    INFO(p.err);
    REQUIRE(p.code == 0);
    const auto file = BcvFile::open(dir + "/run.bcv");
    const double tr = file->trSeconds();
    REQUIRE(tr > 0);
    // The table's rows, as written by simulate.
    std::ifstream tsv(dir + "/sim/events.tsv");
    std::string line;
    std::getline(tsv, line);
    REQUIRE(line.rfind("onset\tduration", 0) == 0);
    std::vector<RunEvent> expected;
    while (std::getline(tsv, line)) {
        std::istringstream row(line);
        RunEvent e;
        row >> e.onset >> e.duration >> e.trialType;
        e.onset -= 3 * tr;
        expected.push_back(e);
    }
    const std::vector<RunEvent> recorded = fileEvents(*file);
    REQUIRE(recorded.size() == expected.size());
    REQUIRE_FALSE(expected.empty());
    for (size_t i = 0; i < expected.size(); ++i) {
        CHECK(recorded[i].onset == Approx(expected[i].onset));
        CHECK(recorded[i].duration == expected[i].duration);
        CHECK(recorded[i].trialType == expected[i].trialType);
    }
    // The time stamp at the step where the first block starts names it; one step before, rest.
    const RunEvent& first = expected.front();
    const int64_t inside = static_cast<int64_t>(std::ceil(first.onset / tr));
    RenderSettings s;
    s.width = s.height = 64;
    s.time = inside;
    const TimeStampLayout t = annotationLayout(*file, resolveSettings(*file, s)).time;
    REQUIRE(t.lines.size() == 2);
    CHECK(t.lines[1] == (first.trialType.empty() ? "task" : first.trialType));
    s.time = inside - 2;
    CHECK(annotationLayout(*file, resolveSettings(*file, s)).time.lines[1] == "rest");
}
