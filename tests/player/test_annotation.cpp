// The annotation layout: the colour bar against the tables, the time stamp and the
// conditions, and orientation letters that follow the world whatever the file's affine.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "boldcast/annotation.h"
#include "boldcast/bcv.h"
#include "boldcast/affine.h"
#include "boldcast/nifti.h"
#include "boldcast/raycast.h"
#include "boldcast/render_shared.h"
#include "boldcast/view.h"
#include "test_paths.h"

using namespace boldcast;

namespace {

// A 20 mm cube of 1 mm voxels centred on the world origin, whichever way its voxels run:
// `axes[k]` is the world axis (0 x, 1 y, 2 z) voxel axis k follows, `flip[k]` whether it
// runs against it.
Grid cubeGrid(std::array<int, 3> axes, std::array<bool, 3> flip, int n = 20) {
    Grid g;
    g.dims = {n, n, n};
    g.indexToWorld = Mat4{{{0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 0}, {0, 0, 0, 1}}};
    const double half = (n - 1) / 2.0;
    for (size_t k = 0; k < 3; ++k) {
        const size_t row = static_cast<size_t>(axes[k]);
        g.indexToWorld[row][k] = flip[k] ? -1.0 : 1.0;
        g.indexToWorld[row][3] = flip[k] ? half : -half;
    }
    return g;
}

// An oblique grid: rotated 25 degrees about z and 10 about x, with a shear, centred on the origin.
Grid obliqueCube(int n = 20) {
    const double a = 25 * 3.14159265358979323846 / 180, b = 10 * 3.14159265358979323846 / 180;
    const double ca = std::cos(a), sa = std::sin(a), cb = std::cos(b), sb = std::sin(b);
    // Rz(a) · Rx(b) · shear(x += 0.2 y), times 1.1 mm voxels.
    const double L[3][3] = {{ca, -sa * cb, sa * sb}, {sa, ca * cb, -ca * sb}, {0, sb, cb}};
    const double S[3][3] = {{1, 0.2, 0}, {0, 1, 0}, {0, 0, 1}};
    Grid g;
    g.dims = {n, n, n};
    const double half = (n - 1) / 2.0;
    for (size_t r = 0; r < 3; ++r) {
        double t = 0;
        for (size_t c = 0; c < 3; ++c) {
            double v = 0;
            for (size_t k = 0; k < 3; ++k) v += L[r][k] * S[k][c];
            g.indexToWorld[r][c] = 1.1 * v;
            t -= 1.1 * v * half;
        }
        g.indexToWorld[r][3] = t;
    }
    g.indexToWorld[3] = {0, 0, 0, 1};
    return g;
}

// A structural volume with a bright ball at world `at` (mm), nothing else.
FloatVolume ballIn(const Grid& g, const Vec3& at, double radius = 3.5) {
    FloatVolume v(g, 0.0f);
    for (int64_t k = 0; k < g.dims[2]; ++k)
        for (int64_t j = 0; j < g.dims[1]; ++j)
            for (int64_t i = 0; i < g.dims[0]; ++i) {
                const Vec3 p = transformPoint(g.indexToWorld, {double(i), double(j), double(k)});
                const double d = std::hypot(p[0] - at[0], p[1] - at[1], p[2] - at[2]);
                if (d < radius) v.at(i, j, k) = 1000.0f;
            }
    return v;
}

std::shared_ptr<const BcvFile> writeStructural(const std::string& path, const FloatVolume& v) {
    BcvWriter w(path, {});
    w.setStructural(v);
    Json extra = Json::object();
    Json display = Json::object();
    display.set("window", Json::arrayOf(std::vector<double>{0, 1000}));
    extra.set("display", display);
    w.finish(extra);
    return BcvFile::open(path);
}

// A functional run with `steps` steps of TR 2 s and the given activity metadata.
std::shared_ptr<const BcvFile> writeRun(const std::string& path, const Json& activity, int steps = 10) {
    Grid g;
    g.dims = {12, 10, 8};
    BcvWriter w(path, {});
    w.setStructural(FloatVolume(g, 100.0f));
    w.beginActivity(g, steps, 2.0);
    std::vector<float> a(g.voxelCount(), 0.0f);
    a[g.index(5, 5, 4)] = 6.0f;
    for (int t = 0; t < steps; ++t) w.addStep(a.data(), 2.0 * t);
    Json extra = Json::object();
    extra.set("activity", activity);
    w.finish(extra);
    return BcvFile::open(path);
}

const OrientationLetter* findLetter(const AnnotationLayout& l, const std::string& text) {
    for (const OrientationLetter& o : l.letters)
        if (o.text == text) return &o;
    return nullptr;
}

Rgba8 entry(const ColourLut& lut, int i) {
    const auto& c = lut.rgb[static_cast<size_t>(i)];
    return {c[0], c[1], c[2], 255};
}

}  // namespace

TEST_CASE("annotation: the colour bar runs the positive map down to thrPos, a gap, the negative map down to -2 thrNeg",
          "[annotation]") {
    const std::string dir = test::scratchDir("annotation-bar");
    Json act = Json::object();
    act.set("units", "psc");
    act.set("default_threshold", 0.8);
    const auto file = writeRun(dir + "/run.bcv", act);
    RenderSettings s;
    s.width = 300;
    s.height = 200;
    s.thresholdNeg = 1.5;  // the two ends differ
    s.posLut = builtinLut("hot");
    const RenderSettings r = resolveSettings(*file, s);
    const AnnotationLayout l = annotationLayout(*file, r);
    const AnnotationMetrics m = annotationMetrics(300, 200);
    const ColourBarLayout& b = l.bar;
    REQUIRE(b.shown);
    CHECK(b.units == "% signal change");
    // At the right edge, a margin in, centred vertically.
    CHECK(b.rect.x + b.rect.w == Approx(300 - m.margin));
    CHECK(b.rect.w == m.barWidth);
    CHECK(std::fabs(b.rect.y + b.rect.h / 2 - 100) <= 1);
    REQUIRE(static_cast<int>(b.rows.size()) == static_cast<int>(b.rect.h));
    REQUIRE(b.positiveRows == b.negativeRows);
    REQUIRE(b.positiveRows >= 2);
    // The ends are the tables' top entries, the thresholds their first.
    CHECK(b.rows.front() == entry(r.posLut, 255));
    CHECK(b.rows[static_cast<size_t>(b.positiveRows - 1)] == entry(r.posLut, 0));
    CHECK(b.rows[static_cast<size_t>(b.positiveRows + b.neutralRows)] == entry(r.negLut, 0));
    CHECK(b.rows.back() == entry(r.negLut, 255));
    // Every row of a map is the entry the renderer takes at that row's activity.
    for (int row = 0; row < b.positiveRows; ++row) {
        const double v = 2 * 0.8 - 0.8 * row / (b.positiveRows - 1.0);
        const float level = shared::activityLevel(static_cast<float>(v), 0.8f);
        CHECK(b.rows[static_cast<size_t>(row)] == entry(r.posLut, shared::tableIndex(level)));
    }
    // Ticks at both ends and both thresholds, on their rows, labelled with the values.
    REQUIRE(b.ticks.size() == 4);
    CHECK(b.ticks[0].value == Approx(1.6));
    CHECK(b.ticks[0].label == ">=1.6");
    CHECK(b.ticks[0].y == Approx(b.rect.y + 0.5));
    CHECK(b.ticks[1].value == Approx(0.8));
    CHECK(b.ticks[1].label == "0.8");
    CHECK(b.ticks[1].y == Approx(double(b.rect.y) + b.positiveRows - 0.5));
    CHECK(b.ticks[2].value == Approx(-1.5));
    CHECK(b.ticks[2].label == "-1.5");
    CHECK(b.ticks[2].y == Approx(double(b.rect.y) + b.positiveRows + b.neutralRows + 0.5));
    CHECK(b.ticks[3].label == "<=-3");
    CHECK(b.ticks[3].y == Approx(b.rect.y + b.rect.h - 0.5));
    // Drawn as fills: the rows' colours among them, each label a text right of nothing but left of its tick.
    size_t rowFills = 0;
    for (const AnnotationFill& f : l.fills)
        if (f.rect.x == b.rect.x && f.rect.w == b.rect.w && f.rect.h == 1) {
            const size_t row = static_cast<size_t>(f.rect.y - b.rect.y);
            CHECK(f.colour == b.rows[row]);
            ++rowFills;
        }
    CHECK(rowFills == b.rows.size());
    for (const BarTick& t : b.ticks) {
        bool labelled = false;
        for (const AnnotationText& x : l.texts) labelled |= x.text == t.label && x.x < b.rect.x && x.y == t.y && x.alignX == AlignX::Right;
        CHECK(labelled);
    }

    SECTION("units named as prep names them") {
        CHECK(unitsLabel("z") == "z");
        CHECK(unitsLabel("diff") == "difference");
    }
    SECTION("no bar where no activity is drawn") {
        RenderSettings st = r;
        st.mode = shared::kModeStructural;
        CHECK_FALSE(annotationLayout(*file, st).bar.shown);
        const auto anat = writeStructural(dir + "/anat.bcv", FloatVolume(cubeGrid({0, 1, 2}, {false, false, false}), 1.0f));
        const AnnotationLayout none = annotationLayout(*anat, resolveSettings(*anat, s));
        CHECK_FALSE(none.bar.shown);
        CHECK_FALSE(none.time.shown);
        CHECK(none.texts.size() == none.letters.size());  // only the letters
    }
}

TEST_CASE("annotation: the time stamp gives seconds and the 0-based step, and the conditions of the file's events",
          "[annotation]") {
    const std::string dir = test::scratchDir("annotation-time");
    Json act = Json::object();
    act.set("units", "z");
    Json events = Json::array();
    for (const auto& e : std::vector<std::tuple<double, double, const char*>>{{4, 4, "faces"}, {7.5, 0, "button"}, {12, 6, ""}}) {
        Json row = Json::object();
        row.set("onset", std::get<0>(e));
        row.set("duration", std::get<1>(e));
        row.set("trial_type", std::get<2>(e));
        events.push(row);
    }
    act.set("events", events);
    const auto file = writeRun(dir + "/run.bcv", act);
    RenderSettings s;
    s.width = s.height = 128;
    const auto at = [&](int64_t t) {
        s.time = t;
        return annotationLayout(*file, resolveSettings(*file, s)).time;
    };
    const TimeStampLayout t3 = at(3);  // [6, 8): faces and the button press
    REQUIRE(t3.shown);
    CHECK(t3.seconds == 6.0);
    CHECK(t3.step == 3);
    CHECK(t3.lastStep == 9);
    REQUIRE(t3.lines.size() == 2);
    CHECK(t3.lines[0] == "t = 6.0 s   step 3/9");
    CHECK(t3.lines[1] == "faces + button");
    CHECK(at(4).lines[1] == "rest");  // [8, 10): faces ended at 8
    CHECK(at(6).lines[1] == "task");  // [12, 14): the event of no trial type
    CHECK(at(8).lines[1] == "task");  // [16, 18): still in it
    CHECK(at(9).lines[1] == "rest");
    // The stamp's lines are drawn at the top left.
    const AnnotationMetrics m = annotationMetrics(128, 128);
    s.time = 3;
    const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, s));
    bool drawn = false;
    for (const AnnotationText& x : l.texts) drawn |= x.text == t3.lines[0] && x.x == m.margin && x.y == m.margin;
    CHECK(drawn);

    SECTION("a file from before prep recorded events shows no condition") {
        Json old = Json::object();
        old.set("units", "z");
        const auto oldFile = writeRun(dir + "/old.bcv", old);
        s.time = 3;
        const TimeStampLayout t = annotationLayout(*oldFile, resolveSettings(*oldFile, s)).time;
        CHECK_FALSE(t.hasEvents);
        CHECK(t.lines.size() == 1);
    }
    SECTION("a malformed event names itself") {
        Json bad = Json::object();
        Json list = Json::array();
        Json row = Json::object();
        row.set("onset", "soon");
        row.set("duration", 1.0);
        list.push(row);
        bad.set("events", list);
        const auto badFile = writeRun(dir + "/bad.bcv", bad);
        CHECK_THROWS_WITH(fileEvents(*badFile), Catch::Contains("activity.events[0]") && Catch::Contains("onset"));
    }
    SECTION("the seconds keep the TR's decimals") {
        CHECK(activeConditions({{0.0, 0.0, "a"}}, 0.0, 0.72) == std::vector<std::string>{"a"});
        CHECK(activeConditions({{0.72, 0.0, "a"}}, 0.0, 0.72).empty());
    }
}

TEST_CASE("annotation: a step prep censored says so, with its framewise displacement", "[annotation]") {
    const std::string dir = test::scratchDir("annotation-censored");
    // writeRun's grid and steps, with the motion record beside the activity.
    Grid g;
    g.dims = {12, 10, 8};
    const auto write = [&](const std::string& name, const Json& censored, const Json& fd) {
        BcvWriter w(dir + "/" + name, {});
        w.setStructural(FloatVolume(g, 100.0f));
        w.beginActivity(g, 10, 2.0);
        std::vector<float> a(g.voxelCount(), 0.0f);
        for (int t = 0; t < 10; ++t) w.addStep(a.data(), 2.0 * t);
        Json act = Json::object();
        act.set("units", "z");
        act.set("censored", censored);
        Json extra = Json::object();
        extra.set("activity", act);
        if (!fd.isNull()) {
            Json motion = Json::object();
            motion.set("framewise_displacement", fd);
            extra.set("motion", motion);
        }
        w.finish(extra);
        return BcvFile::open(dir + "/" + name);
    };
    const std::vector<double> fd = {0, 0.1, 1.26, 0.2, 0.1, 0.94, 0.1, 0.1, 0.1, 0.1};
    const auto file = write("run.bcv", Json::arrayOf(std::vector<int>{2, 5}), Json::arrayOf(fd));
    RenderSettings s;
    s.width = s.height = 128;
    const auto at = [&](const std::shared_ptr<const BcvFile>& f, int64_t t) {
        s.time = t;
        return annotationLayout(*f, resolveSettings(*f, s));
    };
    const AnnotationLayout l2 = at(file, 2);
    CHECK(l2.time.censored);
    CHECK(l2.time.framewiseDisplacement == 1.26);
    REQUIRE(l2.time.lines.size() == 2);
    CHECK(l2.time.lines[0] == "t = 4.0 s   step 2/9");
    CHECK(l2.time.lines[1] == "censored (FD 1.3 mm)");
    // Drawn under the first line, as every front end draws the layout's texts.
    bool drawn = false;
    for (const AnnotationText& x : l2.texts) drawn |= x.text == "censored (FD 1.3 mm)";
    CHECK(drawn);
    CHECK(at(file, 5).time.lines[1] == "censored (FD 0.9 mm)");
    const TimeStampLayout t3 = at(file, 3).time;
    CHECK_FALSE(t3.censored);
    CHECK(t3.framewiseDisplacement == 0.2);
    CHECK(t3.lines.size() == 1);
    // A file without the displacements still marks the step.
    const auto bare = write("bare.bcv", Json::arrayOf(std::vector<int>{4}), Json());
    CHECK(at(bare, 4).time.lines.back() == "censored");
    CHECK(stepMotion(*bare, 4).framewiseDisplacement == -1);
    // Malformed records name their field.
    const auto bad = write("bad.bcv", Json::arrayOf(std::vector<double>{1.5}), Json());
    CHECK_THROWS_WITH(stepMotion(*bad, 1), Catch::Contains("activity.censored[0]") && Catch::Contains("1.5"));
    const auto badFd = write("badfd.bcv", Json::array(), Json::arrayOf(std::vector<std::string>{"x"}));
    CHECK_THROWS_WITH(stepMotion(*badFd, 0), Catch::Contains("motion.framewise_displacement[0]"));
    // null is fMRIPrep's n/a (the first volume): censored, no displacement to show.
    Json na = Json::array();
    na.push(Json());
    const auto naFd = write("nafd.bcv", Json::arrayOf(std::vector<int>{0}), na);
    CHECK(stepMotion(*naFd, 0).censored);
    CHECK(stepMotion(*naFd, 0).framewiseDisplacement == -1);
    CHECK(at(naFd, 0).time.lines.back() == "censored");
}

namespace {

// writeRun's grid with `steps` steps, activity.censored and the motion record `motion` (none when null).
std::shared_ptr<const BcvFile> writeMotionRun(const std::string& path, int steps, const std::vector<int64_t>& censored,
                                              const Json& motion) {
    Grid g;
    g.dims = {12, 10, 8};
    BcvWriter w(path, {});
    w.setStructural(FloatVolume(g, 100.0f));
    w.beginActivity(g, steps, 2.0);
    std::vector<float> a(g.voxelCount(), 0.0f);
    a[g.index(5, 5, 4)] = 6.0f;
    for (int t = 0; t < steps; ++t) w.addStep(a.data(), 2.0 * t);
    Json act = Json::object();
    act.set("units", "z");
    act.set("censored", Json::arrayOf(censored));
    Json extra = Json::object();
    extra.set("activity", act);
    if (!motion.isNull()) extra.set("motion", motion);
    w.finish(extra);
    return BcvFile::open(path);
}

const AnnotationFill* findFill(const AnnotationLayout& l, const PixelRect& r, size_t* index = nullptr) {
    for (size_t i = 0; i < l.fills.size(); ++i) {
        const PixelRect& f = l.fills[i].rect;
        if (f.x == r.x && f.y == r.y && f.w == r.w && f.h == r.h) {
            if (index) *index = i;
            return &l.fills[i];
        }
    }
    return nullptr;
}

const AnnotationText* findText(const AnnotationLayout& l, const std::string& text) {
    for (const AnnotationText& t : l.texts)
        if (t.text == text) return &t;
    return nullptr;
}

Json sixParameters(const std::vector<double>& transX, const std::vector<double>& rotZ) {
    Json p = Json::object();
    const std::vector<double> zero(transX.size(), 0.0);
    p.set("trans_x", Json::arrayOf(transX));
    p.set("trans_y", Json::arrayOf(zero));
    p.set("trans_z", Json::arrayOf(zero));
    p.set("rot_x", Json::arrayOf(zero));
    p.set("rot_y", Json::arrayOf(zero));
    p.set("rot_z", Json::arrayOf(rotZ));
    return p;
}

}  // namespace

TEST_CASE("annotation: the motion record's parameters and source are read, and a malformed one names its field", "[annotation]") {
    const std::string dir = test::scratchDir("annotation-parameters");
    const std::vector<double> tx = {0, 0.5, 0.25, -0.5}, rz = {0, 0.01, 0.0, 0.02};
    Json motion = Json::object();
    motion.set("framewise_displacement", Json::arrayOf(std::vector<double>{0, 1.0, 0.75, 1.75}));
    motion.set("parameters", sixParameters(tx, rz));
    motion.set("source", "realignment");
    const FileMotion f = fileMotion(*writeMotionRun(dir + "/run.bcv", 4, {}, motion));
    CHECK(f.hasParameters);
    CHECK(f.source == "realignment");
    CHECK(f.parameters[0] == tx);
    CHECK(f.parameters[5] == rz);
    CHECK(f.parameters[2] == std::vector<double>(4, 0.0));
    // Without them: none.
    Json bare = Json::object();
    bare.set("framewise_displacement", Json::arrayOf(std::vector<double>{0, 1, 1, 1}));
    const FileMotion none = fileMotion(*writeMotionRun(dir + "/bare.bcv", 4, {}, bare));
    CHECK_FALSE(none.hasParameters);
    CHECK(none.source.empty());

    const auto fails = [&](const std::string& name, const Json& m) {
        const auto file = writeMotionRun(dir + "/" + name, 4, {}, m);
        try {
            fileMotion(*file);
        } catch (const FormatError& e) {
            CHECK(e.file() == file->path());
            return std::string(e.what());
        }
        FAIL("no error for " << name);
        return std::string();
    };
    Json missing = motion;
    Json p = sixParameters(tx, rz);
    Json five = Json::object();
    for (const auto& [k, v] : p.members())
        if (k != "rot_y") five.set(k, v);
    missing.set("parameters", five);
    const std::string noRotY = fails("missing.bcv", missing);
    CHECK_THAT(noRotY, Catch::Contains("metadata motion.parameters.rot_y") && Catch::Contains("missing"));

    Json shortRun = motion;
    shortRun.set("parameters", sixParameters({0, 0.5, 0.25}, {0, 0.01, 0.0}));
    CHECK_THAT(fails("short.bcv", shortRun),
               Catch::Contains("metadata motion.parameters.trans_x = 3 values") && Catch::Contains("one value per step (4)"));

    Json badEntry = motion;
    Json bp = sixParameters(tx, rz);
    Json rotY = Json::arrayOf(std::vector<double>{0, 0, 0});
    rotY.push("wobbly");
    bp.set("rot_y", rotY);
    badEntry.set("parameters", bp);
    CHECK_THAT(fails("entry.bcv", badEntry), Catch::Contains("metadata motion.parameters.rot_y[3]") && Catch::Contains("wobbly"));

    Json nullEntry = motion;
    Json np = sixParameters(tx, rz);
    Json transZ = Json::arrayOf(std::vector<double>{0});
    transZ.push(Json());
    transZ.push(0.0);
    transZ.push(0.0);
    np.set("trans_z", transZ);
    nullEntry.set("parameters", np);
    CHECK_THAT(fails("null.bcv", nullEntry), Catch::Contains("metadata motion.parameters.trans_z[1] = null") && Catch::Contains("finite number of mm"));

    Json notObject = motion;
    notObject.set("parameters", Json::arrayOf(tx));
    CHECK_THAT(fails("array.bcv", notObject), Catch::Contains("metadata motion.parameters ="));

    Json badSource = motion;
    badSource.set("source", 3.0);
    CHECK_THAT(fails("source.bcv", badSource), Catch::Contains("metadata motion.source = 3") && Catch::Contains("must be a string"));
}

TEST_CASE("annotation: the motion strip has a bar a step to the scale, censored steps in red, the cursor at the step and the FD label",
          "[annotation]") {
    const std::string dir = test::scratchDir("annotation-motion");
    const int W = 240, H = 200, T = 10;
    Json fd = Json::array();
    fd.push(Json());  // the first volume's n/a
    const std::vector<double> values = {0.1, 1.2, 0.2, 0.1, 0.8, 0.1, 0.1, 0.3, 0.1};  // steps 1..9
    for (const double v : values) fd.push(v);
    Json motion = Json::object();
    motion.set("framewise_displacement", fd);
    motion.set("fd_censor_mm", 0.5);
    const std::vector<int64_t> censored = {2, 5};
    const auto file = writeMotionRun(dir + "/run.bcv", T, censored, motion);
    RenderSettings s;
    s.width = W;
    s.height = H;
    const auto at = [&](const std::shared_ptr<const BcvFile>& f, int64_t t, const AnnotationParts& parts = {}) {
        s.time = t;
        return annotationLayout(*f, resolveSettings(*f, s), parts);
    };
    const AnnotationMetrics m = annotationMetrics(W, H);
    const AnnotationLayout l = at(file, 3);
    const MotionStripLayout& ms = l.motion;
    REQUIRE(ms.shown);
    REQUIRE(l.bar.shown);
    // Along the bottom edge, a margin in, left of the colour bar and its tick labels.
    CHECK(ms.rect.x == m.margin);
    CHECK(ms.rect.y + ms.rect.h == H - m.margin);
    CHECK(ms.rect.h == m.motionHeight);
    const float slot = ms.rect.w / T;
    CHECK(slot == std::floor(slot));
    REQUIRE(slot >= 3);
    CHECK(ms.rect.x + ms.rect.w <= l.bar.rect.x - 1 - m.tickLength - m.fontSize);
    // The scale: the largest FD (above the censor level).
    CHECK(ms.scaleMm == 1.2);
    CHECK(ms.scaleLabel == "1.2 mm");
    REQUIRE(ms.bars.size() == static_cast<size_t>(T));
    const float bottom = H - m.margin;
    for (int t = 0; t < T; ++t) {
        INFO("step " << t);
        const MotionBar& b = ms.bars[static_cast<size_t>(t)];
        CHECK(b.firstStep == t);
        CHECK(b.lastStep == t);
        CHECK(b.rect.x == m.margin + slot * static_cast<float>(t));
        CHECK(b.rect.w == slot - 1);
        const bool isCensored = t == 2 || t == 5;
        CHECK(b.censored == isCensored);
        if (t == 0) {
            // n/a: no bar.
            CHECK(std::isnan(b.framewiseDisplacement));
            CHECK(b.rect.h == 0);
            CHECK(findFill(l, b.rect) == nullptr);
            continue;
        }
        const double v = values[static_cast<size_t>(t - 1)];
        CHECK(b.framewiseDisplacement == v);
        CHECK(b.rect.h == Approx(m.motionHeight * v / 1.2));
        CHECK(b.rect.y + b.rect.h == Approx(bottom));
        const AnnotationFill* fill = findFill(l, b.rect);
        REQUIRE(fill);
        const AnnotationFill* other = findFill(l, ms.bars[isCensored ? 1 : 2].rect);
        REQUIRE(other);
        CHECK(fill->colour != other->colour);
        // Red for censored: red well above green and blue.
        const Rgba8& red = isCensored ? fill->colour : other->colour;
        CHECK(red[0] > red[1] + 100);
        CHECK(red[0] > red[2] + 100);
    }
    // The tallest bar reaches the top: the scale is its FD.
    CHECK(ms.bars[2].rect.y == Approx(ms.rect.y));
    // The cursor: step 3's column, the chart's height, drawn before (under) its bar.
    CHECK(ms.step == 3);
    CHECK(ms.cursor.x == m.margin + 3 * slot);
    CHECK(ms.cursor.w == slot);
    CHECK(ms.cursor.y == ms.rect.y);
    CHECK(ms.cursor.h == ms.rect.h);
    size_t cursorAt = 0, barAt = 0;
    REQUIRE(findFill(l, ms.cursor, &cursorAt));
    REQUIRE(findFill(l, ms.bars[3].rect, &barAt));
    CHECK(cursorAt < barAt);
    // The censor level: 0.5 mm of 1.2, one row.
    REQUIRE(ms.hasCensorLine);
    CHECK(ms.censorY == std::floor(bottom - m.motionHeight * static_cast<float>(0.5 / 1.2)));
    CHECK(findFill(l, {ms.rect.x, ms.censorY, ms.rect.w, 1}) != nullptr);
    // The labels above the chart: the step's FD at its left, the scale's top at its right.
    CHECK(ms.framewiseDisplacement == 0.2);
    CHECK(ms.label == "FD 0.20 mm");
    const AnnotationText* label = findText(l, "FD 0.20 mm");
    REQUIRE(label);
    CHECK(label->x == ms.rect.x);
    CHECK(label->y < ms.rect.y);
    CHECK(label->alignY == AlignY::Bottom);
    const AnnotationText* scale = findText(l, "1.2 mm");
    REQUIRE(scale);
    CHECK(scale->x == ms.rect.x + ms.rect.w);
    CHECK(scale->alignX == AlignX::Right);
    // The letters keep clear of the strip and its labels.
    REQUIRE_FALSE(l.letters.empty());
    const float letterSize = std::round(1.3f * m.fontSize);
    for (const OrientationLetter& o : l.letters) CHECK(o.y + letterSize / 2 <= label->y - m.fontSize);

    // Step 0: n/a; step 2: censored, its bar under the cursor.
    CHECK(at(file, 0).motion.label == "FD n/a");
    CHECK(at(file, 0).motion.framewiseDisplacement == -1);
    const AnnotationLayout l2 = at(file, 2);
    CHECK(l2.motion.label == "FD 1.20 mm");
    CHECK(l2.motion.cursor.x == m.margin + 2 * slot);

    SECTION("the part flag turns it off, and a file without a motion record has none") {
        const AnnotationLayout off = at(file, 3, {true, true, true, false});
        CHECK_FALSE(off.motion.shown);
        // The same picture as the file without its motion record (step 3 is not censored).
        const auto plain = writeMotionRun(dir + "/plain.bcv", T, censored, Json());
        const AnnotationLayout p = at(plain, 3);
        CHECK_FALSE(p.motion.shown);
        REQUIRE(off.fills.size() == p.fills.size());
        for (size_t i = 0; i < p.fills.size(); ++i) {
            CHECK(off.fills[i].rect.x == p.fills[i].rect.x);
            CHECK(off.fills[i].rect.y == p.fills[i].rect.y);
            CHECK(off.fills[i].colour == p.fills[i].colour);
        }
        REQUIRE(off.texts.size() == p.texts.size());
        for (size_t i = 0; i < p.texts.size(); ++i) {
            CHECK(off.texts[i].text == p.texts[i].text);
            CHECK(off.texts[i].x == p.texts[i].x);
            CHECK(off.texts[i].y == p.texts[i].y);
        }
        CHECK(l.fills.size() > p.fills.size());
        CHECK(findText(p, "1.2 mm") == nullptr);
    }
    SECTION("a picture too narrow for the labels side by side, or too short to clear the time stamp, gets none") {
        s.width = s.height = 64;
        CHECK_FALSE(at(file, 3).motion.shown);
        s.width = 400;
        s.height = 40;
        CHECK_FALSE(at(file, 3).motion.shown);
        s.height = 200;
        CHECK(at(file, 3).motion.shown);
    }
    SECTION("without displacements, Power's from the parameters") {
        Json pm = Json::object();
        // trans_x steps 0.3 mm at 1; rot_z 0.004 rad at 2: 50 mm x 0.004 = 0.2 mm.
        std::vector<double> tx(T, 0.3), rz(T, 0.004);
        tx[0] = 0.0;
        rz[0] = rz[1] = 0.0;
        pm.set("parameters", sixParameters(tx, rz));
        pm.set("source", "confounds");
        const auto fromParams = writeMotionRun(dir + "/params.bcv", T, {}, pm);
        const MotionStripLayout pms = at(fromParams, 1).motion;
        REQUIRE(pms.shown);
        CHECK(pms.scaleMm == Approx(0.3));
        CHECK(pms.bars[0].framewiseDisplacement == 0.0);
        CHECK(pms.bars[1].framewiseDisplacement == Approx(0.3));
        CHECK(pms.bars[2].framewiseDisplacement == Approx(0.2));
        CHECK(pms.bars[3].framewiseDisplacement == 0.0);
        CHECK(pms.bars[2].rect.h == Approx(m.motionHeight * 0.2 / 0.3));
        CHECK(pms.label == "FD 0.30 mm");
        CHECK_FALSE(pms.hasCensorLine);
    }
    SECTION("a run longer than the chart is wide: a column of several steps, their largest FD, red when any is censored") {
        const int N = 600;
        Json longFd = Json::array();
        for (int t = 0; t < N; ++t) longFd.push(t == 301 ? 2.0 : 0.01 * (t % 7));
        Json lm = Json::object();
        lm.set("framewise_displacement", longFd);
        const auto longRun = writeMotionRun(dir + "/long.bcv", N, {301}, lm);
        const MotionStripLayout lms = at(longRun, 450).motion;
        REQUIRE(lms.shown);
        REQUIRE(lms.bars.size() < static_cast<size_t>(N));
        CHECK(lms.rect.w == static_cast<float>(lms.bars.size()));
        int64_t next = 0;
        for (const MotionBar& b : lms.bars) {
            CHECK(b.firstStep == next);
            CHECK(b.rect.w == 1);
            double most = 0;
            for (int64_t t = b.firstStep; t <= b.lastStep; ++t) most = std::max(most, t == 301 ? 2.0 : 0.01 * static_cast<double>(t % 7));
            CHECK(b.framewiseDisplacement == most);
            CHECK(b.censored == (b.firstStep <= 301 && 301 <= b.lastStep));
            next = b.lastStep + 1;
        }
        CHECK(next == N);
        const auto cursor = std::find_if(lms.bars.begin(), lms.bars.end(), [](const MotionBar& b) { return b.firstStep <= 450 && 450 <= b.lastStep; });
        REQUIRE(cursor != lms.bars.end());
        CHECK(lms.cursor.x == cursor->rect.x);
    }
}

TEST_CASE("annotation: orientation letters follow the world, whichever way the file's voxels run", "[annotation]") {
    const std::string dir = test::scratchDir("annotation-letters");
    // The same world (a cube about the origin) in voxel orders and flips, and obliquely;
    // in it a ball 6 mm toward the subject's left, anterior or superior.
    struct Case {
        const char* name;
        Grid grid;
    };
    const std::vector<Case> cases = {{"RAS", cubeGrid({0, 1, 2}, {false, false, false})},
                                     {"LPS", cubeGrid({0, 1, 2}, {true, true, false})},
                                     {"SIL (permuted)", cubeGrid({2, 0, 1}, {false, true, true})},
                                     {"oblique, sheared", obliqueCube()}};
    const char* const toward[3] = {"L", "A", "S"};
    const Vec3 balls[3] = {{-6, 0, 0}, {0, 6, 0}, {0, 0, 6}};
    struct View {
        double azimuth, elevation;
        bool perspective;
    };
    for (const View& v : {View{0, 0, true}, View{90, 0, false}, View{-35, 25, true}, View{160, -40, false}}) {
        RenderSettings s;
        s.width = 160;
        s.height = 120;
        s.mode = shared::kModeMip;
        s.camera.azimuthDeg = v.azimuth;
        s.camera.elevationDeg = v.elevation;
        s.camera.perspective = v.perspective;
        std::vector<OrientationLetter> reference;
        for (const Case& c : cases) {
            INFO(c.name << ", azimuth " << v.azimuth << ", elevation " << v.elevation);
            for (int a = 0; a < 3; ++a) {
                INFO("the ball toward " << toward[a]);
                const auto file = writeStructural(dir + "/" + std::to_string(&c - cases.data()) + "-" + std::to_string(a) + ".bcv",
                                                  ballIn(c.grid, balls[a]));
                const RenderSettings r = resolveSettings(*file, s);
                const AnnotationLayout l = annotationLayout(*file, r);
                REQUIRE(l.letters.size() >= 4);
                if (reference.empty()) reference = l.letters;
                // The same labels at the same places as for the RAS file.
                REQUIRE(l.letters.size() == reference.size());
                for (const OrientationLetter& ref : reference) {
                    INFO(ref.text);
                    const OrientationLetter* o = findLetter(l, ref.text);
                    REQUIRE(o);
                    CHECK(o->x == Approx(ref.x).margin(0.5));
                    CHECK(o->y == Approx(ref.y).margin(0.5));
                }
                // And the label with that letter sits on the side of the centre where the
                // renderer's own picture shows the ball.
                const std::array<double, 2> d = screenDirection(*file, r, balls[a]);
                if (std::hypot(d[0], d[1]) < 3) continue;  // nearly along the view: no letter
                CpuRenderer renderer(file);
                std::vector<uint8_t> img(static_cast<size_t>(s.width) * s.height * 4);
                renderer.render(r, img.data());
                double sx = 0, sy = 0, sw = 0;
                for (int y = 0; y < s.height; ++y)
                    for (int x = 0; x < s.width; ++x) {
                        const double w = img[(static_cast<size_t>(y) * s.width + x) * 4 + 3];
                        sx += w * x;
                        sy += w * y;
                        sw += w;
                    }
                REQUIRE(sw > 0);
                const double bx = sx / sw - (s.width - 1) / 2.0, by = sy / sw - (s.height - 1) / 2.0;
                CHECK(bx * d[0] + by * d[1] > 0);  // the picture agrees with the projection
                bool found = false;
                for (const OrientationLetter& o : l.letters)
                    if (o.text.find(toward[a]) != std::string::npos) {
                        found = true;
                        CHECK((o.x - s.width / 2.0) * bx + (o.y - s.height / 2.0) * by > 0);
                    }
                CHECK(found);
            }
        }
    }

    SECTION("the default camera: the subject's right on the image's left, superior up, A and P along the view") {
        const auto file = writeStructural(dir + "/ras.bcv", ballIn(cases[0].grid, {-5, 4, 3}));
        RenderSettings s;
        s.width = s.height = 200;
        const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, s));
        REQUIRE(l.letters.size() == 4);
        const OrientationLetter *R = findLetter(l, "R"), *L = findLetter(l, "L"), *S = findLetter(l, "S"), *I = findLetter(l, "I");
        REQUIRE((R && L && S && I));
        CHECK(R->x < 30);
        CHECK(L->x > 170);
        CHECK(R->y == Approx(100).margin(0.5));
        CHECK(S->y < 30);
        CHECK(I->y > 170);
        CHECK(S->x == Approx(100).margin(0.5));
        CHECK_FALSE(findLetter(l, "A"));
        CHECK_FALSE(findLetter(l, "P"));
    }
    SECTION("seen level from between two axes, their letters share a label, the nearer axis first") {
        const auto file = writeStructural(dir + "/ras.bcv", ballIn(cases[0].grid, {-5, 4, 3}));
        RenderSettings s;
        s.width = s.height = 200;
        s.camera.azimuthDeg = 30;  // from the right front: screen left is mostly R, partly P
        const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, s));
        CHECK(findLetter(l, "RP"));
        CHECK(findLetter(l, "LA"));
        CHECK(findLetter(l, "RP")->x < 100);
    }
}

TEST_CASE("annotation: the 48 axis orders of one brain give the same letters at the same places", "[annotation][shared]") {
    const std::string dir = test::requireFixture("nifti/orientation");
    const std::string scratch = test::scratchDir("annotation-orientation");
    RenderSettings s;
    s.width = 180;
    s.height = 140;
    s.camera.azimuthDeg = -35;
    s.camera.elevationDeg = 25;
    std::vector<OrientationLetter> reference;
    int files = 0;
    std::vector<std::string> paths;
    for (const auto& e : std::filesystem::directory_iterator(dir))
        if (e.path().string().size() > 7 && e.path().string().substr(e.path().string().size() - 7) == ".nii.gz") paths.push_back(e.path().string());
    std::sort(paths.begin(), paths.end());
    // RAS first: the reference.
    std::stable_partition(paths.begin(), paths.end(), [](const std::string& p) { return std::filesystem::path(p).filename() == "RAS.nii.gz"; });
    REQUIRE(std::filesystem::path(paths.front()).filename() == "RAS.nii.gz");
    for (const std::string& path : paths) {
        INFO(path);
        const NiftiHeader h = readNiftiHeader(path);
        Grid g;
        g.dims = {h.dims[0], h.dims[1], h.dims[2]};
        g.indexToWorld = h.bestAffine();
        // The letters need the grid, not the voxels.
        const auto file = writeStructural(scratch + "/" + std::to_string(files) + ".bcv", FloatVolume(g, 1.0f));
        const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, s));
        if (reference.empty()) reference = l.letters;
        REQUIRE(l.letters.size() == reference.size());
        for (const OrientationLetter& ref : reference) {
            INFO(ref.text);
            const OrientationLetter* o = findLetter(l, ref.text);
            REQUIRE(o);
            CHECK(o->x == Approx(ref.x).margin(0.5));
            CHECK(o->y == Approx(ref.y).margin(0.5));
        }
        ++files;
    }
    CHECK(files == 48);
    REQUIRE(reference.size() == 6);  // seen from above the left front, every axis shows
}

namespace {

// writeRun's grid with 10 steps, a default threshold of 3.1, the inference record `inference`
// (none when null) and a motion record of framewise displacements (none when `withMotion` is false).
std::shared_ptr<const BcvFile> writeInferenceRun(const std::string& path, const Json& inference, bool withMotion = true) {
    Grid g;
    g.dims = {12, 10, 8};
    BcvWriter w(path, {});
    w.setStructural(FloatVolume(g, 100.0f));
    w.beginActivity(g, 10, 2.0);
    std::vector<float> a(g.voxelCount(), 0.0f);
    a[g.index(5, 5, 4)] = 6.0f;
    for (int t = 0; t < 10; ++t) w.addStep(a.data(), 2.0 * t);
    Json act = Json::object();
    act.set("units", "z");
    act.set("default_threshold", 3.1);
    if (!inference.isNull()) act.set("inference", inference);
    Json extra = Json::object();
    extra.set("activity", act);
    if (withMotion) {
        Json motion = Json::object();
        motion.set("framewise_displacement", Json::arrayOf(std::vector<double>{0, 0.1, 1.2, 0.2, 0.1, 0.8, 0.1, 0.1, 0.3, 0.1}));
        extra.set("motion", motion);
    }
    w.finish(extra);
    return BcvFile::open(path);
}

// prep's record for a cluster-corrected events-mode map (the example of its format).
Json clusterRecord(bool withLegend) {
    Json r = Json::object();
    r.set("method", "cluster");
    r.set("statistic", "t");
    r.set("df", 113);
    r.set("effective_samples", Json());
    r.set("cut", 3.1);
    r.set("p", 0.0025);
    r.set("q", Json());
    r.set("cluster_p", 0.05);
    r.set("cluster_min_voxels", 23);
    r.set("permutations", 1000);
    r.set("prewhitening", "AR(1)");
    if (withLegend) r.set("legend", "|t|>3.10 p<0.0025 df113, cluster p<0.05 (>=23 vox, 1000 perm), AR(1)");
    return r;
}

bool overlaps(const PixelRect& a, const PixelRect& b) {
    return a.x < b.x + b.w && b.x < a.x + a.w && a.y < b.y + b.h && b.y < a.y + a.h;
}

}  // namespace

TEST_CASE("annotation: the inference legend is wrapped under the colour bar, inside the picture, clear of the motion strip and the letters",
          "[annotation][inference]") {
    const std::string dir = test::scratchDir("annotation-inference");
    const auto file = writeInferenceRun(dir + "/run.bcv", clusterRecord(true));
    RenderSettings s;  // 512 x 512
    s.time = 3;
    const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, s));
    const AnnotationMetrics m = annotationMetrics(512, 512);
    const ColourBarLayout& b = l.bar;
    REQUIRE(b.shown);
    CHECK(b.inferenceLegend == "|t|>3.10 p<0.0025 df113, cluster p<0.05 (>=23 vox, 1000 perm), AR(1)");
    // By hand: font 18, margin 10, the bar's rows 142..370, its strip 111.2 wide (the widest tick label
    // "<=-6.2"). The legend's font is 14 (8.4 a character); from the bottom tick's label (371 + 9, +3.5)
    // to the bottom margin (502) six lines fit. Each clause (", " outside parentheses) from a new line,
    // the strip's 10 characters a line take nine lines, 11 to 13 eight, 14 seven, 15 six:
    CHECK(m.inferenceSize == 14);
    CHECK(b.rect.y == 142);
    CHECK(b.rect.y + b.rect.h == 371);
    const std::vector<std::string> lines = {"|t|>3.10", "p<0.0025 df113,", "cluster p<0.05", "(>=23 vox, 1000", "perm),", "AR(1)"};
    CHECK(b.inference == lines);
    CHECK(b.inferenceSize == 14);
    // Right-aligned at the bar's right edge, the last line on the bottom margin, the box as wide as 15 characters.
    const PixelRect& r = b.inferenceRect;
    CHECK(r.x + r.w == Approx(512 - m.margin));
    CHECK(r.w == Approx(15 * 8.4));
    CHECK(r.h == Approx(5 * 17.5 + 14));
    CHECK(r.y + r.h == Approx(512 - m.margin));
    CHECK(r.y > b.rect.y + b.rect.h + m.fontSize / 2);  // below the lowest tick's label
    CHECK(r.x >= 0);
    // Each line a text of the layout, in order, after the bar's own.
    size_t found = 0, unitsAt = 0;
    for (size_t i = 0; i < l.texts.size(); ++i) {
        const AnnotationText& t = l.texts[i];
        if (t.text == "z") unitsAt = i;
        if (found < lines.size() && t.text == lines[found]) {
            INFO(t.text);
            CHECK(i > unitsAt);
            CHECK(t.x == Approx(r.x + r.w));
            CHECK(t.y == Approx(r.y + 17.5 * static_cast<double>(found)));
            CHECK(t.size == 14);
            CHECK(t.alignX == AlignX::Right);
            CHECK(t.alignY == AlignY::Top);
            ++found;
        }
    }
    CHECK(found == lines.size());
    // Wider than the strip: the motion strip ends a margin left of it, and keeps its labels.
    const MotionStripLayout& ms = l.motion;
    REQUIRE(ms.shown);
    CHECK(ms.rect.x + ms.rect.w <= r.x - m.margin);
    CHECK(ms.rect.w == 350);  // floor(376 - 10 - 10) = 356 pixels, 35 a step
    CHECK_FALSE(overlaps(r, {ms.rect.x, ms.rect.y - 1.5f * m.fontSize, ms.rect.w, ms.rect.h + 1.5f * m.fontSize}));
    // Below the time stamp; no letter on it.
    CHECK(r.y > m.margin + 1.25f * m.fontSize);
    const float letterSize = std::round(1.3f * m.fontSize);
    REQUIRE(l.letters.size() == 4);
    for (const OrientationLetter& o : l.letters) {
        INFO(o.text);
        const float half = 0.6f * letterSize * static_cast<float>(o.text.size()) / 2;
        CHECK_FALSE(overlaps(r, {o.x - half, o.y - letterSize / 2, 2 * half, letterSize}));
    }

    SECTION("a file without the record gets no legend and the picture it got before") {
        const auto plain = writeInferenceRun(dir + "/plain.bcv", Json());
        const AnnotationLayout p = annotationLayout(*plain, resolveSettings(*plain, s));
        CHECK(p.bar.inferenceLegend.empty());
        CHECK(p.bar.inference.empty());
        CHECK(p.bar.inferenceRect.w == 0);
        CHECK(p.bar.inferenceRect.h == 0);
        CHECK_FALSE(fileInference(*plain).present);
        CHECK(inferenceLegend(fileInference(*plain)).empty());
        // The motion strip to the bar strip's left edge (512 - 111.2): floor(400.8 - 10) = 390 pixels, 39 a step.
        REQUIRE(p.motion.shown);
        CHECK(p.motion.rect.w == 390);
        // The ticks, the units, the time stamp, the letters and the strip's two labels; nothing else.
        CHECK(p.texts.size() == 4 + 1 + 1 + 4 + 2);
        // Without the motion strip the two files differ by the legend's lines alone.
        const AnnotationParts noMotion{true, true, true, false};
        const AnnotationLayout with = annotationLayout(*file, resolveSettings(*file, s), noMotion);
        const AnnotationLayout without = annotationLayout(*plain, resolveSettings(*plain, s), noMotion);
        REQUIRE(with.fills.size() == without.fills.size());
        for (size_t i = 0; i < without.fills.size(); ++i) {
            CHECK(with.fills[i].rect.x == without.fills[i].rect.x);
            CHECK(with.fills[i].rect.y == without.fills[i].rect.y);
            CHECK(with.fills[i].colour == without.fills[i].colour);
        }
        std::vector<AnnotationText> rest;
        for (const AnnotationText& t : with.texts)
            if (std::find(lines.begin(), lines.end(), t.text) == lines.end()) rest.push_back(t);
        REQUIRE(rest.size() == without.texts.size());
        for (size_t i = 0; i < rest.size(); ++i) {
            CHECK(rest[i].text == without.texts[i].text);
            CHECK(rest[i].x == without.texts[i].x);
            CHECK(rest[i].y == without.texts[i].y);
        }
    }
    SECTION("a legend that fits the bar's strip leaves the motion strip where it was") {
        Json shortRecord = Json::object();
        shortRecord.set("method", "t");
        shortRecord.set("legend", "|t|>3.10 AR(1)");
        const auto shortFile = writeInferenceRun(dir + "/short.bcv", shortRecord);
        const AnnotationLayout sl = annotationLayout(*shortFile, resolveSettings(*shortFile, s));
        // Ten characters a line in the strip (91.2 pixels): two lines.
        CHECK(sl.bar.inference == std::vector<std::string>{"|t|>3.10", "AR(1)"});
        CHECK(sl.bar.inferenceRect.x >= 512 - 111.2f + m.margin);
        CHECK(sl.motion.rect.w == 390);
    }
    SECTION("without a motion strip, letters that would land on the legend keep above it") {
        const auto still = writeInferenceRun(dir + "/still.bcv", clusterRecord(true), false);
        const auto bare = writeInferenceRun(dir + "/bare.bcv", Json(), false);
        const auto onBox = [&](const AnnotationLayout& x, const PixelRect& box) {
            int n = 0;
            for (const OrientationLetter& o : x.letters) {
                const float half = 0.6f * letterSize * static_cast<float>(o.text.size()) / 2;
                n += overlaps(box, {o.x - half, o.y - letterSize / 2, 2 * half, letterSize});
            }
            return n;
        };
        int landing = 0;
        for (int az = -180; az < 180; az += 15)
            for (const int el : {-60, -35, -15, 15, 35, 60}) {
                INFO("azimuth " << az << ", elevation " << el);
                RenderSettings view = s;
                view.camera.azimuthDeg = az;
                view.camera.elevationDeg = el;
                const AnnotationLayout o = annotationLayout(*still, resolveSettings(*still, view));
                REQUIRE_FALSE(o.bar.inference.empty());
                const AnnotationLayout before = annotationLayout(*bare, resolveSettings(*bare, view));
                CHECK(onBox(o, o.bar.inferenceRect) == 0);
                if (onBox(before, o.bar.inferenceRect) == 0) {
                    // Where none would, the letters are where they were.
                    REQUIRE(o.letters.size() == before.letters.size());
                    for (size_t i = 0; i < o.letters.size(); ++i) {
                        CHECK(o.letters[i].x == before.letters[i].x);
                        CHECK(o.letters[i].y == before.letters[i].y);
                    }
                } else {
                    ++landing;
                    for (const OrientationLetter& x : o.letters) CHECK(x.y + letterSize / 2 < o.bar.inferenceRect.y);
                }
            }
        CHECK(landing > 0);  // some views do put a letter there
    }
    SECTION("a legend of nothing but spaces draws nothing") {
        Json blank = Json::object();
        blank.set("legend", "   ");
        const auto blankFile = writeInferenceRun(dir + "/blank.bcv", blank);
        const AnnotationLayout bl = annotationLayout(*blankFile, resolveSettings(*blankFile, s));
        CHECK(bl.bar.inference.empty());
        CHECK(bl.motion.rect.w == 390);
    }
    SECTION("a picture too small for it at any width has none") {
        s.width = s.height = 128;
        const AnnotationLayout small = annotationLayout(*file, resolveSettings(*file, s));
        CHECK(small.bar.inferenceLegend == b.inferenceLegend);
        CHECK(small.bar.inference.empty());
        const auto plain = writeInferenceRun(dir + "/plain.bcv", Json());
        CHECK(small.texts.size() == annotationLayout(*plain, resolveSettings(*plain, s)).texts.size());
    }
    SECTION("a contact sheet sets it in the bar's strip right of the tiles, the strip widened for it") {
        std::vector<RenderSettings> tiles;
        for (int t = 0; t < 4; ++t) {
            RenderSettings tile;
            tile.width = tile.height = 160;
            tile.time = t;
            tiles.push_back(resolveSettings(*file, tile));
        }
        const SheetLayout sheet = contactSheetLayout(*file, tiles, 2, false);
        const auto plain = writeInferenceRun(dir + "/plain.bcv", Json());
        const SheetLayout before = contactSheetLayout(*plain, tiles, 2, false);
        const ColourBarLayout& sb = sheet.layout.bar;
        REQUIRE_FALSE(sb.inference.empty());
        const AnnotationMetrics sm = annotationMetrics(320, 320);
        CHECK(sheet.width > before.width);
        CHECK(sheet.height == before.height);
        CHECK(sb.inferenceRect.x >= static_cast<float>(sheet.tilesX + 320) + sm.margin);  // right of the tiles and the letters' band
        CHECK(sb.inferenceRect.x + sb.inferenceRect.w == Approx(static_cast<float>(sheet.width) - sm.margin));
        CHECK(sb.inferenceRect.y + sb.inferenceRect.h == Approx(static_cast<float>(sheet.height) - sm.margin));
        CHECK(sb.inferenceRect.y > sb.rect.y + sb.rect.h);
        CHECK(before.layout.bar.inference.empty());
    }
}

TEST_CASE("annotation: the inference legend composed from the record's fields where it gives no line", "[annotation][inference]") {
    const std::string dir = test::scratchDir("annotation-inference-fields");
    // The cluster record without its line reads as prep's own line.
    const FileInference cluster = fileInference(*writeInferenceRun(dir + "/cluster.bcv", clusterRecord(false)));
    CHECK(cluster.present);
    CHECK(cluster.method == "cluster");
    CHECK(cluster.df == 113);
    CHECK(std::isnan(cluster.effectiveSamples));
    CHECK(std::isnan(cluster.q));
    CHECK(cluster.permutations == 1000);
    CHECK(inferenceLegend(cluster) == "|t|>3.10 p<0.0025 df113, cluster p<0.05 (>=23 vox, 1000 perm), AR(1)");

    Json fdr = Json::object();
    fdr.set("method", "fdr");
    fdr.set("statistic", "t");
    fdr.set("df", 113);
    fdr.set("cut", 3.52);
    fdr.set("p", 0.00043);
    fdr.set("q", 0.05);
    fdr.set("cluster_p", Json());
    fdr.set("cluster_min_voxels", 10);
    fdr.set("permutations", Json());
    fdr.set("prewhitening", "AR(2)");
    const auto fdrFile = writeInferenceRun(dir + "/fdr.bcv", fdr);
    CHECK(inferenceLegend(fileInference(*fdrFile)) == "|t|>3.52 p<0.00043 df113, FDR q<0.05, clusters >=10 vox, AR(2)");
    // What the colour bar carries.
    RenderSettings s;
    CHECK(annotationLayout(*fdrFile, resolveSettings(*fdrFile, s)).bar.inferenceLegend ==
          "|t|>3.52 p<0.00043 df113, FDR q<0.05, clusters >=10 vox, AR(2)");

    // Design-free: the power's cut, the effective samples, no prewhitening to name (the AR model sets the
    // noise scale, nothing is whitened), no cleanup.
    Json power = Json::object();
    power.set("method", "power");
    power.set("statistic", "chi2");
    power.set("df", Json());
    power.set("effective_samples", 58.3);
    power.set("cut", 1.52);
    power.set("p", 0.001);
    power.set("cluster_min_voxels", 1);
    power.set("prewhitening", "none (brain AR(1) noise model)");
    CHECK(inferenceLegend(fileInference(*writeInferenceRun(dir + "/power.bcv", power))) == "power>1.52 p<0.001 n_eff 58.3");

    // A voxelwise |t| cut with a fractional df and no p.
    Json plainT = Json::object();
    plainT.set("method", "t");
    plainT.set("statistic", "t");
    plainT.set("df", 112.74);
    plainT.set("cut", 3.0);
    CHECK(inferenceLegend(fileInference(*writeInferenceRun(dir + "/t.bcv", plainT))) == "|t|>3.00 df112.7");

    SECTION("a malformed entry names its field") {
        const auto fails = [&](const std::string& name, const Json& record) {
            const auto f = writeInferenceRun(dir + "/" + name, record);
            try {
                fileInference(*f);
            } catch (const FormatError& e) {
                CHECK(e.file() == f->path());
                return std::string(e.what());
            }
            FAIL("no error for " << name);
            return std::string();
        };
        Json badP = fdr;
        badP.set("p", 2.0);
        CHECK_THAT(fails("p.bcv", badP), Catch::Contains("metadata activity.inference.p = 2") && Catch::Contains("probability"));
        Json badMethod = fdr;
        badMethod.set("method", 3);
        CHECK_THAT(fails("method.bcv", badMethod), Catch::Contains("metadata activity.inference.method = 3") && Catch::Contains("string"));
        Json badCut = fdr;
        badCut.set("cut", "high");
        CHECK_THAT(fails("cut.bcv", badCut), Catch::Contains("metadata activity.inference.cut"));
        CHECK_THAT(fails("array.bcv", Json::arrayOf(std::vector<int>{1})), Catch::Contains("metadata activity.inference ="));
    }
}

TEST_CASE("annotation: the file's text in ASCII for fonts that have no more", "[annotation][inference]") {
    CHECK(asciiText("|t|>3.10 p<0.0025") == "|t|>3.10 p<0.0025");
    CHECK(asciiText("\xcf\x87\xc2\xb2 \xe2\x89\xa5 4.2, p \xe2\x89\xa4 0.001 \xe2\x80\x93 AR(1)") == "chi2 >= 4.2, p <= 0.001 - AR(1)");
    CHECK(asciiText("3 \xc3\x97 2 \xe2\x88\x92 1") == "3 x 2 - 1");
    // Another character one "?" (the check mark, three bytes; an emoji, four), a stray byte "?", a tab a space.
    CHECK(asciiText("ok \xe2\x9c\x93 \xf0\x9f\x99\x82") == "ok ? ?");
    CHECK(asciiText("a\xff" "b\tc") == "a?b c");
    CHECK(asciiText("cut \xe2\x89") == "cut ??");  // a sequence cut short
    // The legend drawn in ASCII whatever the file wrote.
    const std::string dir = test::scratchDir("annotation-inference-ascii");
    Json record = Json::object();
    record.set("method", "power");
    record.set("legend", "\xcf\x87\xc2\xb2 > 4.2 (p \xe2\x89\xa4 0.001) \xe2\x9c\x93");
    const auto file = writeInferenceRun(dir + "/run.bcv", record);
    RenderSettings s;
    const AnnotationLayout l = annotationLayout(*file, resolveSettings(*file, s));
    CHECK(l.bar.inferenceLegend == "chi2 > 4.2 (p <= 0.001) ?");
    REQUIRE_FALSE(l.bar.inference.empty());
    std::string drawn;
    for (const std::string& line : l.bar.inference) drawn += (drawn.empty() ? "" : " ") + line;
    CHECK(drawn == "chi2 > 4.2 (p <= 0.001) ?");
    for (const AnnotationText& t : l.texts)
        for (const char c : t.text) CHECK(static_cast<unsigned char>(c) < 0x80);
}
