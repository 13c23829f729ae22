// The GL backend: uploads, the per-frame uniform block and the draw. The march itself
// is in shaders/ (prelude.glsl + one file per mode) and render_shared.h, beside raycast.cpp.
#include "boldcast/gl_renderer.h"

#include "gl/gl_api.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <iterator>
#include <map>
#include <string>
#include <vector>


#include "boldcast/parallel.h"
#include "boldcast/reuse.h"
#include "boldcast/skip_grid.h"
#include "boldcast/view.h"
#include "gl/program.h"
#include "gl/shader_sources.h"

namespace boldcast {

namespace {

std::vector<gl::SourcePart> embedded(std::initializer_list<const char*> names) {
    std::vector<gl::SourcePart> parts;
    for (const char* n : names) parts.push_back({n, gl::embeddedSource(n)});
    return parts;
}

// The shaders' uniform block `Frame` (prelude.glsl, where its layout is drawn), byte
// for byte as std140 lays it out; uploaded whole once per frame.
struct FrameBlock {
    ViewRays rays;
    glm::vec3 invDims;
    float sQuant;
    glm::vec3 invFuncDims;
    float sOffset;
    glm::ivec3 cellMax;
    float invCell;
    float cellSize, height, winLo, winInv, thrPos, thrNeg, dt, invDt, ert, actGain;
    float quantSlack;
    int32_t maxSteps;
};
// std140: a struct at a multiple of 16 and as long as its members rounded up to 16, a
// vec3 at a multiple of 16 with a scalar after it in the same 16 bytes, a vec4 array
// at a stride of 16, an int or a bool as 4 bytes.
static_assert(offsetof(ViewRays, base) == 0 && offsetof(ViewRays, uScale) == 12, "std140");
static_assert(offsetof(ViewRays, du) == 16 && offsetof(ViewRays, uOffset) == 28, "std140");
static_assert(offsetof(ViewRays, dv) == 32 && offsetof(ViewRays, vScale) == 44, "std140");
static_assert(offsetof(ViewRays, eye) == 48 && offsetof(ViewRays, vOffset) == 60, "std140");
static_assert(offsetof(ViewRays, dir) == 64 && offsetof(ViewRays, perspective) == 76, "std140");
static_assert(offsetof(ViewRays, boxHi) == 80 && offsetof(ViewRays, planeCount) == 92, "std140");
static_assert(offsetof(ViewRays, planes) == 96 && sizeof(ViewRays::planes) == 16 * kMaxClipPlanes, "std140");
static_assert(offsetof(ViewRays, toFunc) == 224 && sizeof(ViewRays::toFunc) == 48, "std140");
static_assert(offsetof(ViewRays, hasFunc) == 272 && offsetof(ViewRays, pad2) == 284 && sizeof(ViewRays) == 288, "std140");
static_assert(offsetof(FrameBlock, rays) == 0, "std140");
static_assert(offsetof(FrameBlock, invDims) == 288 && offsetof(FrameBlock, sQuant) == 300, "std140");
static_assert(offsetof(FrameBlock, invFuncDims) == 304 && offsetof(FrameBlock, sOffset) == 316, "std140");
static_assert(offsetof(FrameBlock, cellMax) == 320 && offsetof(FrameBlock, invCell) == 332, "std140");
static_assert(offsetof(FrameBlock, cellSize) == 336 && offsetof(FrameBlock, height) == 340, "std140");
static_assert(offsetof(FrameBlock, winLo) == 344 && offsetof(FrameBlock, winInv) == 348, "std140");
static_assert(offsetof(FrameBlock, thrPos) == 352 && offsetof(FrameBlock, thrNeg) == 356, "std140");
static_assert(offsetof(FrameBlock, dt) == 360 && offsetof(FrameBlock, invDt) == 364, "std140");
static_assert(offsetof(FrameBlock, ert) == 368 && offsetof(FrameBlock, actGain) == 372, "std140");
static_assert(offsetof(FrameBlock, quantSlack) == 376 && offsetof(FrameBlock, maxSteps) == 380, "std140");
static_assert(sizeof(FrameBlock) == 384, "std140");
constexpr GLuint kFrameBinding = 0;  // the uniform buffer binding point of the block
// Texture units of the samplers.
constexpr GLint kUnitStructural = 0, kUnitActivity = 1, kUnitTables = 2, kUnitCells = 3;
constexpr GLint kUnitUnionCells = 4, kUnitFront = 5, kUnitFrontState = 6;
// BC_FRONT (prelude.glsl): a frame on its own, one that stores the rays' fronts, one that resumes from them.
constexpr int kFrontNone = 0, kFrontStore = 1, kFrontResume = 2;
#ifdef BOLDCAST_GLES
// GLES has no clamp-to-border: the activity textures carry a border of zero texels
// (never written) and the shader shifts its coordinates by it (BC_ACTIVITY_PAD), so
// that a sample beyond the grid blends toward 0 exactly as the desktop's border does.
constexpr int kActivityPad = 1;
#else
constexpr int kActivityPad = 0;
#endif

std::string glString(GLenum e) {
    const GLubyte* s = glGetString(e);
    return s ? reinterpret_cast<const char*>(s) : "";
}

std::string dimsText(const std::array<int64_t, 3>& d) { return toString(d[0]) + "x" + toString(d[1]) + "x" + toString(d[2]); }

// After a batch of GL calls: a GL error becomes a GlError naming what was being done.
void check(const char* what, const std::string& renderer) {
    const GLenum e = glGetError();
    if (e == GL_NO_ERROR) return;
    while (glGetError() != GL_NO_ERROR) {
    }
    const std::string code = e == GL_OUT_OF_MEMORY ? "out of GPU memory" : "GL error 0x" + [&] {
        char b[16];
        std::snprintf(b, sizeof b, "%04x", e);
        return std::string(b);
    }();
    throw GlError(std::string(what) + ": " + code + " (" + renderer + ")");
}

GLuint makeTexture3D(GLenum filter, GLenum wrap) {
    GLuint t = 0;
    glGenTextures(1, &t);
    glBindTexture(GL_TEXTURE_3D, t);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, static_cast<GLint>(filter));
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, static_cast<GLint>(filter == GL_NEAREST_MIPMAP_NEAREST ? GL_NEAREST : filter));
    for (GLenum w : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R}) glTexParameteri(GL_TEXTURE_3D, w, static_cast<GLint>(wrap));
#ifndef BOLDCAST_GLES
    if (wrap == GL_CLAMP_TO_BORDER) {
        const float zero[4] = {0, 0, 0, 0};
        glTexParameterfv(GL_TEXTURE_3D, GL_TEXTURE_BORDER_COLOR, zero);
    }
#endif
    return t;
}

#ifdef BOLDCAST_GLES
constexpr GLenum kActivityWrap = GL_CLAMP_TO_EDGE;  // the zero border is in the texture

// The context's extensions (GLES 3 lists them one by one).
bool hasExtension(const char* name) {
    GLint n = 0;
    glGetIntegerv(GL_NUM_EXTENSIONS, &n);
    for (GLint i = 0; i < n; ++i) {
        const GLubyte* e = glGetStringi(GL_EXTENSIONS, static_cast<GLuint>(i));
        if (e && std::strstr(reinterpret_cast<const char*>(e), name)) return true;
    }
    return false;
}
#else
constexpr GLenum kActivityWrap = GL_CLAMP_TO_BORDER;
#endif

}  // namespace

struct GlRenderer::Impl {
    const BcvFile* f = nullptr;
    GlOptions opt;
    GlCounters counters;
    std::string renderer, version;
    // A software rasterizer (Mesa llvmpipe, softpipe): its timer queries time the
    // commands' recording, not the rasterization, so frames are timed by the clock.
    bool software = false;
    // Frames timed by the clock to a finished frame: on a software rasterizer, and on
    // GLES (WebGL2 has no timer queries without an extension that browsers withhold).
    bool wallClock = false;
    bool floatTargets = true;  // render() can draw into float textures (GLES: an extension)
    // Programs by configuration (see the BC_ macros of prelude.glsl), compiled on first use.
    std::map<int, GLuint> programs;
    GLuint vao = 0;
    GLuint frameBuffer = 0;  // the uniform buffer of FrameBlock
    GLuint structural = 0, tables = 0, cells = 0, noActivity = 0;
    std::array<int64_t, 3> n{}, fn{};
    float sQuant = 1, sOffset = 0;

    // Activity: resident (one texture per step) or a ring of slots filled on demand.
    bool resident = true;
    std::vector<GLuint> act;        // per step (resident) or per slot
    std::vector<int64_t> slotStep;  // streaming: the step each slot holds (-1: none)
    std::vector<uint64_t> slotUse;  // streaming: last use, for least-recently-used eviction
    uint64_t clock = 0;
    GLuint pbo[2] = {0, 0};
    int pboNext = 0;
    std::vector<uint8_t> scratch;
    std::vector<float> floats;  // GLES: a step's values on their way up

    // Skip cells: the two codes of each padded level-0 cell (see prelude.glsl), as last encoded (for `cells` or `unionCells`).
    std::unique_ptr<SkipGrid> skip;
    std::array<int, 3> cellDims{};
    std::vector<uint8_t> cellData;
    // Per level, for MIP and MinIP: the flags dilated by one cell (see updateCells); per level and channel:
    // the level of the largest empty cell holding the cell, or -1.
    std::vector<std::vector<uint8_t>> dilated;
    std::vector<uint8_t> dilateScratch;
    std::vector<std::vector<int8_t>> emptyAny, emptyAct;
    uint64_t cellGeneration = ~uint64_t(0);  // the SkipGrid generation the codes are of
    std::vector<float> tableData, tableUploaded;

    // The offscreen target of render(): colour and per-pixel counts.
    GLuint fbo = 0, colourTex = 0, countTex = 0;
    int fboW = 0, fboH = 0;

    // Reuse at a still view (boldcast/reuse.h). The cells where activity is visible at some
    // step (the union bounds), coded as `cells`, for the fronts' stop test.
    std::unique_ptr<SkipGrid> unionSkip;
    GLuint unionCells = 0;
    uint64_t unionGeneration = ~uint64_t(0);
    // A view's own target, whose pixels survive from frame to frame: colour and counts
    // (`fbo`, where frames resume), and with them the rays' fronts (`storeFbo`, where a
    // view is primed). Two, least recently used replaced, so that two views drawn in turn
    // (a stereo pair) both reuse.
    struct View {
        bool valid = false;
        RenderSettings s;  // resolved, of the frame the pixels show
        bool fronts = false;  // the mode samples activity: the fronts are stored, and `visible` is of s.time
        std::vector<ScreenRect> visible;  // visibleActivityRects at s.time
        // Per pixel, 1 where priming stored the front: the only pixels a later frame may draw
        // (the others' rays meet no activity at any step, so they never change at this view).
        std::vector<uint8_t> stored;
        int w = 0, h = 0;
        GLuint fbo = 0, storeFbo = 0, colour = 0, counts = 0, front = 0, frontState = 0;
        uint64_t use = 0;
    };
    View views[2];
    uint64_t viewClock = 0;
    GLuint rectVao = 0, rectBuffer = 0;  // the quads over the pixels a frame redraws
    std::vector<uint8_t> mask;
    std::vector<float> rectVertices;
    // Timer queries of draw(), two in flight.
    GLuint queries[2] = {0, 0};
    bool pending[2] = {false, false};
    int queryNext = 0;
    GLuint renderQuery = 0;

    void uploadStep(int64_t t, GLuint tex);
    GLuint slotTexture(size_t slot);
    GLuint activityFor(int64_t t);
    void encodeCells(SkipGrid& grid, bool dilate);
    void updateCells(const RenderSettings& s);
    void updateUnionCells(const RenderSettings& s);
    void updateTables(const RenderSettings& s);
    GLuint program(const RenderSettings& s, uint8_t want, bool count, int front = kFrontNone, bool rects = false);
    void drawFrame(const RenderSettings& s, bool count, int front = kFrontNone, const View* view = nullptr, GLint firstVertex = 0,
                   GLsizei vertices = 0);
    void ensureTarget(int w, int h);
    void ensureView(View& v, int w, int h);
    void deleteView(View& v);
    struct ReuseResult {
        View* view = nullptr;
        uint64_t pixels = 0;
        bool reused = false;
    };
    ReuseResult reuseFrame(const RenderSettings& s, bool count);
    // visibleActivityRects (reuse.h) of the step s.time at s's view.
    std::vector<ScreenRect> visibleRects(const RenderSettings& s) {
        const uint8_t* voxels = f->stepVolume(s.time, visibleScratch);
        return visibleActivityRects(*f, s, viewRays(*f, s), voxels, f->stepInfo(s.time).scale);
    }
    std::vector<uint8_t> visibleScratch;
    GLsizei uploadRects(const std::vector<ScreenRect>& rects, int w, int h, bool outside, uint64_t& pixels, GLsizei& insideVertices,
                        const std::vector<uint8_t>* within = nullptr);

    // Here rather than in ~GlRenderer, so that a constructor that throws half-way
    // releases what it made (deleting the name 0 is a no-op).
    ~Impl() {
        for (auto& p : programs) glDeleteProgram(p.second);
        glDeleteVertexArrays(1, &vao);
        glDeleteBuffers(1, &frameBuffer);
        for (View& v : views) deleteView(v);
        glDeleteVertexArrays(1, &rectVao);
        glDeleteBuffers(1, &rectBuffer);
        GLuint tex[] = {structural, tables, cells, unionCells, noActivity, colourTex, countTex};
        glDeleteTextures(static_cast<GLsizei>(std::size(tex)), tex);
        if (!act.empty()) glDeleteTextures(static_cast<GLsizei>(act.size()), act.data());
        glDeleteBuffers(2, pbo);
        glDeleteFramebuffers(1, &fbo);
        glDeleteQueries(2, queries);
        glDeleteQueries(1, &renderQuery);
    }
};

void checkGlOptions(const GlOptions& o) {
    if (!(o.activityBudgetMB > 0) || o.activityBudgetMB > 1e7)
        throw SettingsError("", "GlOptions::activityBudgetMB", toString(o.activityBudgetMB), "must be a size in MB above 0");
    if (o.prefetchSteps < 0 || o.prefetchSteps > 64)
        throw SettingsError("", "GlOptions::prefetchSteps", toString(o.prefetchSteps), "must be 0..64");
}

GlRenderer::GlRenderer(std::shared_ptr<const BcvFile> file, const GlOptions& options)
    : impl_(std::make_unique<Impl>()), file_(std::move(file)) {
    Impl& m = *impl_;
    m.f = file_.get();
    m.opt = options;
    m.renderer = glString(GL_RENDERER);
    m.version = glString(GL_VERSION);
    for (const char* soft : {"llvmpipe", "softpipe", "SWR", "Software Rasterizer"})
        if (m.renderer.find(soft) != std::string::npos) m.software = true;
    m.wallClock = m.software;
#ifdef BOLDCAST_GLES
    m.wallClock = true;
#endif
    if (m.version.empty()) throw GlError("no current OpenGL context");
#ifdef BOLDCAST_GLES
    if (m.version.rfind("OpenGL ES 3", 0) != 0)
        throw GlError("OpenGL ES 3.0 (WebGL2) is needed; this context is " + m.version + " (" + m.renderer + ")");
    // Activity and 16-bit structural volumes are float textures, filtered.
    if (!hasExtension("OES_texture_float_linear"))
        throw GlError("this WebGL2 context cannot filter float textures (no OES_texture_float_linear) (" + m.renderer + ")");
    m.floatTargets = hasExtension("EXT_color_buffer_float");
#else
    GLint major = 0, minor = 0;
    glGetIntegerv(GL_MAJOR_VERSION, &major);
    glGetIntegerv(GL_MINOR_VERSION, &minor);
    if (major * 10 + minor < 33)
        throw GlError("OpenGL 3.3 is needed; this context is " + m.version + " (" + m.renderer + ")");
#endif
    checkGlOptions(options);
    GLint max3d = 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &max3d);
    m.n = m.f->brickSpace().dims;
    for (int64_t d : m.n)
        if (d > max3d)
            throw GlError(m.f->path() + ": volume " + dimsText(m.n) + " exceeds this GPU's 3D texture limit of " + toString(max3d) +
                          " (" + m.renderer + "); render it with `boldcast render` (CPU)");

    // The default configuration now, so that a shader the driver rejects is reported at once.
    RenderSettings defaults;
    defaults.width = defaults.height = 1;
    m.program(resolveSettings(*m.f, defaults), sampledParts(*m.f, defaults.mode), false);
    glGenVertexArrays(1, &m.vao);
    glGenBuffers(1, &m.frameBuffer);
    glBindBuffer(GL_UNIFORM_BUFFER, m.frameBuffer);
    glBufferData(GL_UNIFORM_BUFFER, sizeof(FrameBlock), nullptr, GL_DYNAMIC_DRAW);
    glBindBuffer(GL_UNIFORM_BUFFER, 0);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);

    // Structural: straight from the mapped file, unsigned normalised (dequantized in the shader).
    m.structural = makeTexture3D(GL_LINEAR, GL_CLAMP_TO_EDGE);
    if (m.f->hasStructural()) {
        const bool u16 = m.f->structuralType() == BcvStructuralType::UInt16;
#ifdef BOLDCAST_GLES
        // GLES 3.0 has no 16-bit normalised textures: q / 65535 as floats, the value a GL_R16 texel reads as.
        if (u16) {
            const size_t count = static_cast<size_t>(m.n[0] * m.n[1] * m.n[2]);
            std::vector<float> unorm(count);
            const uint8_t* q = m.f->structuralVoxels();
            for (size_t i = 0; i < count; ++i) {
                uint16_t v;
                std::memcpy(&v, q + 2 * i, 2);
                unorm[i] = static_cast<float>(v) / 65535.0f;
            }
            glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, static_cast<GLsizei>(m.n[0]), static_cast<GLsizei>(m.n[1]),
                         static_cast<GLsizei>(m.n[2]), 0, GL_RED, GL_FLOAT, unorm.data());
        } else {
            glTexImage3D(GL_TEXTURE_3D, 0, GL_R8, static_cast<GLsizei>(m.n[0]), static_cast<GLsizei>(m.n[1]),
                         static_cast<GLsizei>(m.n[2]), 0, GL_RED, GL_UNSIGNED_BYTE, m.f->structuralVoxels());
        }
#else
        glTexImage3D(GL_TEXTURE_3D, 0, u16 ? GL_R16 : GL_R8, static_cast<GLsizei>(m.n[0]), static_cast<GLsizei>(m.n[1]),
                     static_cast<GLsizei>(m.n[2]), 0, GL_RED, u16 ? GL_UNSIGNED_SHORT : GL_UNSIGNED_BYTE, m.f->structuralVoxels());
#endif
        m.sQuant = static_cast<float>(m.f->structuralScale() * (u16 ? 65535.0 : 255.0));
        m.sOffset = static_cast<float>(m.f->structuralOffset());
    } else {
        const uint8_t zero = 0;
        glTexImage3D(GL_TEXTURE_3D, 0, GL_R8, 1, 1, 1, 0, GL_RED, GL_UNSIGNED_BYTE, &zero);
    }
    check("uploading the structural volume", m.renderer);

    m.noActivity = makeTexture3D(GL_LINEAR, kActivityWrap);
    const float zero = 0.0f;
    glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, 1, 1, 1, 0, GL_RED, GL_FLOAT, &zero);
    const int64_t steps = m.f->timesteps();
    if (steps > 0) {
        m.fn = m.f->functionalGrid().dims;
        for (int64_t d : m.fn)
            if (d > max3d)
                throw GlError(m.f->path() + ": functional grid " + dimsText(m.fn) + " exceeds this GPU's 3D texture limit of " +
                              toString(max3d) + " (" + m.renderer + ")");
        const double stepMB = static_cast<double>(m.fn[0] * m.fn[1] * m.fn[2]) * 4.0 / (1024.0 * 1024.0);
        m.resident = options.uploadAtOpen && static_cast<double>(steps) * stepMB <= options.activityBudgetMB;
        const int64_t slots =
            m.resident ? steps
                       : std::min<int64_t>(steps, std::max<int64_t>(2 + options.prefetchSteps,
                                                                    static_cast<int64_t>(options.activityBudgetMB / stepMB)));
#ifndef BOLDCAST_GLES
        glGenBuffers(2, m.pbo);
#endif
        m.act.resize(static_cast<size_t>(slots));
        m.slotStep.assign(m.act.size(), -1);
        m.slotUse.assign(m.act.size(), 0);
        // Steps that arrive later get their slots when first shown: a browser clears every
        // texture it allocates, which for a whole run's slots would delay the first frame.
        if (options.uploadAtOpen)
            for (size_t i = 0; i < m.act.size(); ++i) m.slotTexture(i);
        check("allocating the activity textures", m.renderer);
        if (m.resident)
            for (int64_t t = 0; t < steps; ++t) m.uploadStep(t, m.act[static_cast<size_t>(t)]);
    }

    // Skip cells: one code per cell of the padded level 0 (power-of-two dims).
    m.skip = std::make_unique<SkipGrid>(*m.f);
    const int shY = m.skip->paddedShiftY(), shZ = m.skip->paddedShiftZ();
    m.cellDims = {1 << shY, 1 << (shZ - shY), static_cast<int>(m.skip->paddedDimZ())};
    for (int d : m.cellDims)
        if (d > max3d) throw GlError(m.f->path() + ": skip cells " + toString(d) + " a side exceed the 3D texture limit of " + toString(max3d));
    if (m.skip->levels() > 62) throw GlError(m.f->path() + ": more skip levels than a cell code holds");
    m.cells = makeTexture3D(GL_NEAREST, GL_CLAMP_TO_EDGE);
    glTexImage3D(GL_TEXTURE_3D, 0, GL_RG8UI, m.cellDims[0], m.cellDims[1], m.cellDims[2], 0, GL_RG_INTEGER, GL_UNSIGNED_BYTE, nullptr);
    m.cellData.assign(2 * static_cast<size_t>(m.cellDims[0]) * m.cellDims[1] * m.cellDims[2], 0);
    if (m.f->timesteps() > 0) {
        m.unionCells = makeTexture3D(GL_NEAREST, GL_CLAMP_TO_EDGE);
        glTexImage3D(GL_TEXTURE_3D, 0, GL_RG8UI, m.cellDims[0], m.cellDims[1], m.cellDims[2], 0, GL_RG_INTEGER, GL_UNSIGNED_BYTE, nullptr);
    }
    m.dilated.resize(static_cast<size_t>(m.skip->levels()));
    m.emptyAny.resize(static_cast<size_t>(m.skip->levels()));
    m.emptyAct.resize(static_cast<size_t>(m.skip->levels()));

    glGenTextures(1, &m.tables);
    glBindTexture(GL_TEXTURE_2D, m.tables);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, shared::kTfSize, shared::kTableRows, 0, GL_RGBA, GL_FLOAT, nullptr);
    m.tableData.assign(static_cast<size_t>(shared::kTfSize) * shared::kTableRows * 4, 0.0f);
    glGenQueries(2, m.queries);
    glGenQueries(1, &m.renderQuery);
    check("setting up the renderer", m.renderer);
}

GlRenderer::~GlRenderer() = default;

RenderSettings GlRenderer::resolved(const RenderSettings& settings) const { return resolveSettings(*file_, settings); }
bool GlRenderer::activityResident() const { return impl_->resident; }
bool GlRenderer::software() const { return impl_->software; }
const GlCounters& GlRenderer::counters() const { return impl_->counters; }
std::string GlRenderer::rendererName() const { return impl_->renderer; }
std::string GlRenderer::versionString() const { return impl_->version; }

// One step's values (scale · q, as float) through a pixel-buffer object, so that on a
// real GPU the copy into the texture runs asynchronously.
void GlRenderer::Impl::uploadStep(int64_t t, GLuint tex) {
    const size_t count = static_cast<size_t>(fn[0] * fn[1] * fn[2]);
    const uint8_t* q = f->stepVolume(t, scratch);
    const float scale = static_cast<float>(f->stepInfo(t).scale);
    const bool i16 = f->activityType() == BcvActivityType::Int16;
    const auto dequantize = [&](float* dst) {
        if (i16) {
            for (size_t i = 0; i < count; ++i) {
                int16_t v;
                std::memcpy(&v, q + 2 * i, 2);
                dst[i] = static_cast<float>(v) * scale;
            }
        } else {
            for (size_t i = 0; i < count; ++i) dst[i] = static_cast<float>(static_cast<int8_t>(q[i])) * scale;
        }
    };
#ifdef BOLDCAST_GLES
    // WebGL2 maps no buffers: the values go up from client memory, inside the zero border.
    floats.resize(count);
    dequantize(floats.data());
    glBindTexture(GL_TEXTURE_3D, tex);
    glTexSubImage3D(GL_TEXTURE_3D, 0, kActivityPad, kActivityPad, kActivityPad, static_cast<GLsizei>(fn[0]),
                    static_cast<GLsizei>(fn[1]), static_cast<GLsizei>(fn[2]), GL_RED, GL_FLOAT, floats.data());
#else
    glBindBuffer(GL_PIXEL_UNPACK_BUFFER, pbo[pboNext]);
    pboNext ^= 1;
    glBufferData(GL_PIXEL_UNPACK_BUFFER, static_cast<GLsizeiptr>(count * sizeof(float)), nullptr, GL_STREAM_DRAW);
    auto* dst = static_cast<float*>(glMapBufferRange(GL_PIXEL_UNPACK_BUFFER, 0, static_cast<GLsizeiptr>(count * sizeof(float)),
                                                     GL_MAP_WRITE_BIT | GL_MAP_INVALIDATE_BUFFER_BIT));
    if (!dst) {
        glBindBuffer(GL_PIXEL_UNPACK_BUFFER, 0);
        check("mapping an activity upload buffer", renderer);
        throw GlError("mapping an activity upload buffer failed (" + renderer + ")");
    }
    dequantize(dst);
    glUnmapBuffer(GL_PIXEL_UNPACK_BUFFER);
    glBindTexture(GL_TEXTURE_3D, tex);
    glTexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, 0, static_cast<GLsizei>(fn[0]), static_cast<GLsizei>(fn[1]), static_cast<GLsizei>(fn[2]),
                    GL_RED, GL_FLOAT, nullptr);
    glBindBuffer(GL_PIXEL_UNPACK_BUFFER, 0);
#endif
    check("uploading an activity time step", renderer);
    ++counters.activityUploads;
    counters.activityBytes += count * sizeof(float);
}

// The texture of an activity slot, made on first use.
GLuint GlRenderer::Impl::slotTexture(size_t slot) {
    GLuint& t = act[slot];
    if (t) return t;
    t = makeTexture3D(GL_LINEAR, kActivityWrap);
    // Zero-filled by the GL (WebGL: by the spec), so the GLES border stays 0.
    glTexImage3D(GL_TEXTURE_3D, 0, GL_R32F, static_cast<GLsizei>(fn[0] + 2 * kActivityPad), static_cast<GLsizei>(fn[1] + 2 * kActivityPad),
                 static_cast<GLsizei>(fn[2] + 2 * kActivityPad), 0, GL_RED, GL_FLOAT, nullptr);
    return t;
}

GLuint GlRenderer::Impl::activityFor(int64_t t) {
    if (resident) return act[static_cast<size_t>(t)];
    size_t slot = act.size();
    for (size_t i = 0; i < act.size(); ++i)
        if (slotStep[i] == t) slot = i;
    if (slot == act.size()) {
        slot = static_cast<size_t>(std::min_element(slotUse.begin(), slotUse.end()) - slotUse.begin());
        uploadStep(t, slotTexture(slot));
        slotStep[slot] = t;
    }
    slotUse[slot] = ++clock;
    return act[slot];
}

void GlRenderer::prefetch(int64_t time) {
    Impl& m = *impl_;
    const int64_t steps = m.f->timesteps();
    if (m.resident || steps == 0) return;
    for (int i = 1; i <= m.opt.prefetchSteps && i < steps; ++i) {
        const int64_t t = ((time + i) % steps + steps) % steps;
        if (std::find(m.slotStep.begin(), m.slotStep.end(), t) != m.slotStep.end()) continue;
        // Least recently used, never the slot shown now (the newest use).
        const size_t slot = static_cast<size_t>(std::min_element(m.slotUse.begin(), m.slotUse.end()) - m.slotUse.begin());
        m.uploadStep(t, m.slotTexture(slot));
        m.slotStep[slot] = t;
        m.slotUse[slot] = ++m.clock;
    }
}

// SkipGrid's flags as the shader reads them: per padded level-0 cell and per channel
// (any part; activity alone) its flags, or for a cell empty in that channel 4·(L + 1)
// with L the largest empty level around it (found top-down, one pass per level);
// uploaded only when they changed.
//
// For MIP and MinIP every level's flags are first dilated by one cell on each axis. A
// GPU addresses texels in fixed point (llvmpipe: 1/256 of a voxel), so a sample a hair
// inside an empty cell's face may read the voxels beyond it with a weight of up to
// 1/256: for MIP any value above the window's low end counts, so a cell counts as empty
// there only when its neighbours are too. The other modes classify through the
// opacity table, whose range test is widened by one entry, which absorbs that error
// for windows no narrower than the data's range (and dilating would cost them speed
// on llvmpipe, as measured).
void GlRenderer::Impl::updateCells(const RenderSettings& s) {
    skip->update(s);
    if (!s.skip || skip->generation() == cellGeneration) return;  // the shader reads no cells / nothing changed
    cellGeneration = skip->generation();
    encodeCells(*skip, s.mode == shared::kModeMip || s.mode == shared::kModeMinIp);
    glBindTexture(GL_TEXTURE_3D, cells);
    glTexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, 0, cellDims[0], cellDims[1], cellDims[2], GL_RG_INTEGER, GL_UNSIGNED_BYTE, cellData.data());
    ++counters.flagUploads;
    counters.flagBytes += cellData.size();
}

// The union's cells, for the fronts (composite modes: never dilated). Skipping is forced
// on: with it off the grid would flag every cell, and the fronts' stop test needs the
// cells where activity can be visible whether or not the frame skips.
void GlRenderer::Impl::updateUnionCells(const RenderSettings& s) {
    if (!unionSkip) unionSkip = std::make_unique<SkipGrid>(*skip);  // a copy: its structural ranges are computed already
    RenderSettings u = s;
    u.skip = true;
    unionSkip->update(u, f->unionBounds());
    if (unionSkip->generation() == unionGeneration) return;
    unionGeneration = unionSkip->generation();
    encodeCells(*unionSkip, false);
    glBindTexture(GL_TEXTURE_3D, unionCells);
    glTexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, 0, cellDims[0], cellDims[1], cellDims[2], GL_RG_INTEGER, GL_UNSIGNED_BYTE, cellData.data());
    ++counters.flagUploads;
    counters.flagBytes += cellData.size();
}

// The codes of `grid` into cellData.
void GlRenderer::Impl::encodeCells(SkipGrid& grid, bool dilate) {
    for (int L = 0; dilate && L < grid.levels(); ++L) {
        const auto& d = grid.dims(L);
        const std::vector<uint8_t>& g = grid.flags(L);
        std::vector<uint8_t>& out = dilated[static_cast<size_t>(L)];
        out = g;
        dilateScratch.resize(g.size());
        // Separable: an OR of each cell with its two neighbours along x, then y, then z.
        for (int a = 0; a < 3; ++a) {
            const int64_t stride = a == 0 ? 1 : (a == 1 ? d[0] : d[0] * d[1]);
            const int64_t len = d[static_cast<size_t>(a)];
            std::swap(out, dilateScratch);
            const std::vector<uint8_t>& in = dilateScratch;
            parallelFor(0, d[2], 1, [&](int64_t z) {
                for (int64_t y = 0; y < d[1]; ++y)
                    for (int64_t x = 0; x < d[0]; ++x) {
                        const int64_t i = x + d[0] * (y + d[1] * z);
                        const int64_t c = a == 0 ? x : (a == 1 ? y : z);
                        uint8_t bits = in[static_cast<size_t>(i)];
                        if (c > 0) bits |= in[static_cast<size_t>(i - stride)];
                        if (c + 1 < len) bits |= in[static_cast<size_t>(i + stride)];
                        out[static_cast<size_t>(i)] = bits;
                    }
            });
        }
    }
    // Red: undilated, SkipGrid's own codes; dilated, the same made from the dilated levels.
    // Green from the levels of the flags the shader reads.
    const std::vector<std::vector<uint8_t>>& levelFlags = dilate ? dilated : grid.allFlags();
    const uint8_t* gridCodes = dilate ? nullptr : grid.paddedCodes();
    if (dilate) emptyLevels(grid, dilated, kCellStructural | kCellActivity, emptyAny);
    emptyLevels(grid, levelFlags, kCellActivity, emptyAct);
    // The cells of the grid from the levels, the pad cells beyond it from the padded
    // level 0 (flagged for every part sampled).
    const uint8_t* p0 = grid.paddedLevel0();
    const auto& d0 = grid.dims(0);
    const int64_t pw = cellDims[0], ph = cellDims[1];
    parallelFor(0, static_cast<int64_t>(cellDims[2]), 1, [&](int64_t z) {
        for (int64_t y = 0; y < ph; ++y) {
            const size_t prow = static_cast<size_t>(pw * (y + ph * z));
            const bool inside = z < d0[2] && y < d0[1];
            const size_t row = static_cast<size_t>(d0[0] * (y + d0[1] * z));
            for (int64_t x = 0; x < pw; ++x) {
                const size_t i = prow + static_cast<size_t>(x);
                uint8_t a = gridCodes ? gridCodes[i] : p0[i], b = p0[i] & kCellActivity;
                if (inside && x < d0[0]) {
                    const size_t j = row + static_cast<size_t>(x);
                    const int8_t lb = emptyAct[0][j];
                    const uint8_t flags = levelFlags[0][j];
                    if (!gridCodes) {
                        const int8_t la = emptyAny[0][j];
                        a = la >= 0 ? static_cast<uint8_t>(shared::emptyCellCode(la)) : flags;
                    }
                    b = lb >= 0 ? static_cast<uint8_t>(shared::emptyCellCode(lb)) : static_cast<uint8_t>(flags & kCellActivity);
                }
                cellData[2 * i] = a;
                cellData[2 * i + 1] = b;
            }
        }
    });
}

void GlRenderer::Impl::updateTables(const RenderSettings& s) {
    FrameTables t;
    frameTables(s, t);
    // Entry i of row r of the table texture (RGBA).
    const auto entry = [&](int r, int i) {
        return tableData.data() + (static_cast<size_t>(r) * shared::kTfSize + static_cast<size_t>(i)) * 4;
    };
    for (int i = 0; i < shared::kTfSize; ++i) {
        std::copy(t.structural[i], t.structural[i] + 4, entry(shared::kTableStructural, i));
        const auto colour = [&](int r, const float* rgb) {
            float* e = entry(r, i);
            std::copy(rgb, rgb + 3, e);
            e[3] = 1.0f;
        };
        colour(shared::kTableLut, t.lut[i]);
        colour(shared::kTablePositive, t.pos[i]);
        colour(shared::kTableNegative, t.neg[i]);
    }
    if (tableData == tableUploaded) return;
    glBindTexture(GL_TEXTURE_2D, tables);
    glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, shared::kTfSize, shared::kTableRows, GL_RGBA, GL_FLOAT, tableData.data());
    tableUploaded = tableData;
}

GLuint GlRenderer::Impl::program(const RenderSettings& s, uint8_t want, bool count, int front, bool rects) {
    const bool ext = s.mode == shared::kModeMip || s.mode == shared::kModeMinIp;
    const bool over = !ext && s.blend == shared::kBlendActivityOverAnatomy;
    const bool max = s.mode == shared::kModeMip;
    const int parts = ext ? kCellStructural : want;
    if (ext) front = kFrontNone;
    const int key = (ext ? 1 : 0) | (s.skip ? 2 : 0) | (parts << 2) | (over ? 16 : 0) | (count ? 32 : 0) | (max ? 64 : 0) | (front << 7) |
                    (rects ? 512 : 0);
    auto it = programs.find(key);
    if (it != programs.end()) return it->second;
    const std::string options = "#define BC_ACTIVITY_PAD " + std::to_string(kActivityPad) + "\n#define BC_SKIP " + std::to_string(s.skip ? 1 : 0) + "\n#define BC_PARTS " + std::to_string(parts) +
                                "\n#define BC_OVER " + std::to_string(over ? 1 : 0) + "\n#define BC_COUNT " +
                                std::to_string(count ? 1 : 0) + "\n#define BC_MAX " + std::to_string(max ? 1 : 0) +
                                "\n#define BC_FRONT " + std::to_string(front) + "\n";
    std::vector<gl::SourcePart> fragment = {{"(configuration)", options}};
    for (gl::SourcePart& part : embedded({"render_shared.h", "prelude.glsl", ext ? "extremum.frag" : "composite.frag"}))
        fragment.push_back(std::move(part));
    const GLuint id = gl::buildProgram(embedded({rects ? "rects.vert" : "fullscreen.vert"}), fragment);
    // The block and the samplers are bound once: to binding point 0 and the texture units.
    const GLuint block = glGetUniformBlockIndex(id, "Frame");
    GLint blockSize = 0;
    if (block != GL_INVALID_INDEX) glGetActiveUniformBlockiv(id, block, GL_UNIFORM_BLOCK_DATA_SIZE, &blockSize);
    if (block == GL_INVALID_INDEX || blockSize != static_cast<GLint>(sizeof(FrameBlock))) {
        glDeleteProgram(id);
        throw GlError("the shaders' uniform block Frame is " + toString(blockSize) + " bytes where FrameBlock is " +
                      toString(sizeof(FrameBlock)) + " (" + renderer + ")");
    }
    glUniformBlockBinding(id, block, kFrameBinding);
    glUseProgram(id);
    glUniform1i(glGetUniformLocation(id, "uStructural"), kUnitStructural);
    glUniform1i(glGetUniformLocation(id, "uActivity"), kUnitActivity);
    glUniform1i(glGetUniformLocation(id, "uTables"), kUnitTables);
    glUniform1i(glGetUniformLocation(id, "uCells"), kUnitCells);
    glUniform1i(glGetUniformLocation(id, "uUnionCells"), kUnitUnionCells);
    glUniform1i(glGetUniformLocation(id, "uFront"), kUnitFront);
    glUniform1i(glGetUniformLocation(id, "uFrontState"), kUnitFrontState);
    glUseProgram(0);
    check("binding a program's block and samplers", renderer);
    return programs.emplace(key, id).first->second;
}

// Sets the frame's state and draws into the bound framebuffer: one full-viewport triangle,
// or (`vertices` > 0) those of the rectangles' triangles uploadRects put in rectBuffer;
// kFrontResume starts from `view`'s fronts, kFrontStore needs the union's cells up to date
// (updateUnionCells).
//
// A resumed ray skips by the union's cells, not the step's: they flag a superset (every
// sample they leave out is exactly 0 at every step, and activity is invisible at every
// step outside their activity span), so the image is the same, and a time step then
// costs no update of the cells' codes.
void GlRenderer::Impl::drawFrame(const RenderSettings& s, bool count, int front, const View* view, GLint firstVertex, GLsizei vertices) {
    const bool hasFunc = f->timesteps() > 0;
    const uint8_t want = sampledParts(*f, s.mode);
    const bool wantAct = want & kCellActivity;
    if (front == kFrontResume) skip->update(s);  // only for the stats' visible bricks
    else updateCells(s);
    updateTables(s);
    const GLuint actTex = wantAct ? activityFor(s.time) : noActivity;
    FrameBlock u{};
    u.rays = viewRays(*f, s);
    u.invDims = glm::vec3(1.0f / static_cast<float>(n[0]), 1.0f / static_cast<float>(n[1]), 1.0f / static_cast<float>(n[2]));
    u.sQuant = sQuant;
    u.sOffset = sOffset;
    u.quantSlack = 0.01f * std::fabs(sQuant) / (f->structuralType() == BcvStructuralType::UInt16 ? 65535.0f : 255.0f);
    // Of the activity texture, its border included.
    const auto texels = [&](int a) { return static_cast<float>(fn[static_cast<size_t>(a)] + 2 * kActivityPad); };
    u.invFuncDims = hasFunc ? glm::vec3(1.0f / texels(0), 1.0f / texels(1), 1.0f / texels(2)) : glm::vec3(1.0f);
    const FrameScalars sc = frameScalars(s, n);
    u.height = static_cast<float>(s.height);
    u.winLo = sc.winLo;
    u.winInv = sc.winInv;
    u.thrPos = sc.thrPos;
    u.thrNeg = sc.thrNeg;
    u.dt = sc.dt;
    u.invDt = sc.invDt;
    u.ert = sc.ert;
    u.actGain = sc.actGain;
    u.maxSteps = sc.maxSteps;
    u.invCell = 1.0f / static_cast<float>(skip->cellSize());
    u.cellSize = static_cast<float>(skip->cellSize());
    u.cellMax = glm::ivec3(cellDims[0] - 1, cellDims[1] - 1, cellDims[2] - 1);
    glBindBuffer(GL_UNIFORM_BUFFER, frameBuffer);
    glBufferSubData(GL_UNIFORM_BUFFER, 0, sizeof u, &u);
    glBindBuffer(GL_UNIFORM_BUFFER, 0);
    glBindBufferBase(GL_UNIFORM_BUFFER, kFrameBinding, frameBuffer);

    glUseProgram(program(s, want, count, front, vertices > 0));
    glActiveTexture(GL_TEXTURE0 + kUnitStructural);
    glBindTexture(GL_TEXTURE_3D, structural);
    glActiveTexture(GL_TEXTURE0 + kUnitActivity);
    glBindTexture(GL_TEXTURE_3D, actTex);
    glActiveTexture(GL_TEXTURE0 + kUnitTables);
    glBindTexture(GL_TEXTURE_2D, tables);
    glActiveTexture(GL_TEXTURE0 + kUnitCells);
    glBindTexture(GL_TEXTURE_3D, front == kFrontResume ? unionCells : cells);
    if (front != kFrontNone) {
        glActiveTexture(GL_TEXTURE0 + kUnitUnionCells);
        glBindTexture(GL_TEXTURE_3D, unionCells);
    }
    if (front == kFrontResume) {
        glActiveTexture(GL_TEXTURE0 + kUnitFront);
        glBindTexture(GL_TEXTURE_2D, view->front);
        glActiveTexture(GL_TEXTURE0 + kUnitFrontState);
        glBindTexture(GL_TEXTURE_2D, view->frontState);
    }
    glActiveTexture(GL_TEXTURE0);

    glViewport(0, 0, s.width, s.height);
    glDisable(GL_BLEND);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_SCISSOR_TEST);
    glDisable(GL_CULL_FACE);
    if (vertices > 0) {
        glBindVertexArray(rectVao);
        glDrawArrays(GL_TRIANGLES, firstVertex, vertices);
    } else {
        glBindVertexArray(vao);
        glDrawArrays(GL_TRIANGLES, 0, 3);
    }
    glBindVertexArray(0);
    glUseProgram(0);
    check("drawing", renderer);
}

void GlRenderer::draw(const RenderSettings& settings, unsigned fbo, RenderStats* stats) {
    Impl& m = *impl_;
    const RenderSettings s = resolveSettings(*file_, settings);
    // Reuse needs float targets for the fronts (GLES: an extension); without them every frame is drawn whole.
    const bool reuse = s.reuse && m.floatTargets;
    Impl::ReuseResult frame;
    frame.pixels = static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height);
    const auto drawIt = [&] {
        if (!reuse) {
            glBindFramebuffer(GL_DRAW_FRAMEBUFFER, fbo);
            m.drawFrame(s, false);
            return;
        }
        frame = m.reuseFrame(s, false);
        // The view's own pixels to the caller's framebuffer, at its origin.
        glBindFramebuffer(GL_READ_FRAMEBUFFER, frame.view->fbo);
        glReadBuffer(GL_COLOR_ATTACHMENT0);
        glBindFramebuffer(GL_DRAW_FRAMEBUFFER, fbo);
        glDisable(GL_SCISSOR_TEST);
        glBlitFramebuffer(0, 0, s.width, s.height, 0, 0, s.width, s.height, GL_COLOR_BUFFER_BIT, GL_NEAREST);
        glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
        check("copying the frame into the framebuffer", m.renderer);
    };
    const auto fill = [&](double ms) {
        *stats = RenderStats{};
        stats->milliseconds = ms;
        stats->bricksVisibleFraction = m.skip->bricksVisibleFraction();
        stats->pixelsRedrawn = frame.pixels;
        stats->reused = frame.reused;
    };
    if (m.wallClock) {
        // The CPU is the GPU (or the GPU cannot be timed): the frame's work is the wall
        // time until it is finished.
        const auto start = std::chrono::steady_clock::now();
        drawIt();
        glFinish();
#ifdef BOLDCAST_GLES
        // A browser's finish() need not wait for the GPU process; a read of one pixel does.
        if (stats) {
            uint8_t px[4];
            glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo);
            glReadPixels(0, 0, 1, 1, GL_RGBA, GL_UNSIGNED_BYTE, px);
        }
#endif
        if (stats) fill(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count());
        return;
    }
#ifndef BOLDCAST_GLES
    // The query issued two frames ago is read now (normally long finished, so this
    // does not wait for the GPU); its time is reported.
    const int q = m.queryNext;
    m.queryNext ^= 1;
    double ms = 0;
    if (m.pending[q]) {
        GLuint64 ns = 0;
        glGetQueryObjectui64v(m.queries[q], GL_QUERY_RESULT, &ns);
        ms = static_cast<double>(ns) * 1e-6;
        m.pending[q] = false;
    }
    glBeginQuery(GL_TIME_ELAPSED, m.queries[q]);
    drawIt();
    glEndQuery(GL_TIME_ELAPSED);
    m.pending[q] = true;
    if (stats) fill(ms);
#endif
}

namespace {

// A w × h texture a framebuffer renders into, read texel for texel (no filtering).
GLuint makeTexture2D(GLenum internal, GLenum format, GLenum type, int w, int h) {
    GLuint t = 0;
    glGenTextures(1, &t);
    glBindTexture(GL_TEXTURE_2D, t);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexImage2D(GL_TEXTURE_2D, 0, static_cast<GLint>(internal), w, h, 0, format, type, nullptr);
    return t;
}

}  // namespace

void GlRenderer::Impl::ensureTarget(int w, int h) {
    if (fbo && w == fboW && h == fboH) return;
    if (!fbo) glGenFramebuffers(1, &fbo);
    if (colourTex) glDeleteTextures(1, &colourTex);
    if (countTex) glDeleteTextures(1, &countTex);
    if (!floatTargets)
        throw GlError("this WebGL2 context cannot render to float textures (no EXT_color_buffer_float) (" + renderer + ")");
    colourTex = makeTexture2D(GL_RGBA8, GL_RGBA, GL_UNSIGNED_BYTE, w, h);
    countTex = makeTexture2D(GL_RGBA32F, GL_RGBA, GL_FLOAT, w, h);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, colourTex, 0);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, countTex, 0);
    const GLenum bufs[2] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glDrawBuffers(2, bufs);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
        throw GlError("an RGBA8 + RGBA32F framebuffer of " + toString(w) + "x" + toString(h) + " is not supported (" + renderer + ")");
    check("creating the offscreen framebuffer", renderer);
    fboW = w;
    fboH = h;
}


void GlRenderer::Impl::deleteView(View& v) {
    GLuint tex[] = {v.colour, v.counts, v.front, v.frontState};
    glDeleteTextures(static_cast<GLsizei>(std::size(tex)), tex);
    GLuint fbos[] = {v.fbo, v.storeFbo};
    glDeleteFramebuffers(static_cast<GLsizei>(std::size(fbos)), fbos);
    v = View{};
}

// A view's target at w × h (its pixels are lost when the size changes): colour (RGBA8) and
// counts (RGBA32F) in `fbo`; with them the fronts, colour (RGBA32F) and state (RG32F: T
// and k, exact), in `storeFbo`, for a file with activity.
void GlRenderer::Impl::ensureView(View& v, int w, int h) {
    if (v.fbo && v.w == w && v.h == h) return;
    deleteView(v);
    v.colour = makeTexture2D(GL_RGBA8, GL_RGBA, GL_UNSIGNED_BYTE, w, h);
    v.counts = makeTexture2D(GL_RGBA32F, GL_RGBA, GL_FLOAT, w, h);
    const auto complete = [&](const char* what) {
        if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
            throw GlError(std::string(what) + " framebuffer of " + toString(w) + "x" + toString(h) + " is not supported (" + renderer + ")");
    };
    glGenFramebuffers(1, &v.fbo);
    glBindFramebuffer(GL_FRAMEBUFFER, v.fbo);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, v.colour, 0);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, v.counts, 0);
    complete("an RGBA8 + RGBA32F");
    if (f->timesteps() > 0) {
        v.front = makeTexture2D(GL_RGBA32F, GL_RGBA, GL_FLOAT, w, h);
        v.frontState = makeTexture2D(GL_RG32F, GL_RG, GL_FLOAT, w, h);
        glGenFramebuffers(1, &v.storeFbo);
        glBindFramebuffer(GL_FRAMEBUFFER, v.storeFbo);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, v.colour, 0);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, v.counts, 0);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT2, GL_TEXTURE_2D, v.front, 0);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT3, GL_TEXTURE_2D, v.frontState, 0);
        complete("an RGBA8 + RGBA32F + RGBA32F + RG32F");
    }
    check("creating a view's framebuffers", renderer);
    v.w = w;
    v.h = h;
}

// The union of `rects` as disjoint rectangles (the runs of each row of their mask, merged
// with the same run of the rows below), two triangles each, into rectBuffer, and after
// them (`outside`) those of the rest of the frame; returns the vertices, sets
// `insideVertices` to those of the union and `pixels` to the pixels it covers.
GLsizei GlRenderer::Impl::uploadRects(const std::vector<ScreenRect>& rects, int w, int h, bool outside, uint64_t& pixels,
                                      GLsizei& insideVertices, const std::vector<uint8_t>* within) {
    if (within) {
        // A frame from the fronts: the rectangles widened to 8-pixel blocks (a rasterizer
        // shades pixels in groups: many thin quads waste most of each), and only where the
        // fronts are stored. Drawing more pixels from their fronts changes none.
        std::vector<ScreenRect> blocks = rects;
        for (ScreenRect& r : blocks) {
            r.x0 &= ~7;
            r.y0 &= ~7;
            r.x1 = std::min(w, (r.x1 + 7) & ~7);
            r.y1 = std::min(h, (r.y1 + 7) & ~7);
        }
        rectMask(blocks, w, h, mask);
        pixels = 0;
        for (size_t i = 0; i < mask.size(); ++i) pixels += (mask[i] &= (*within)[i]);
    } else {
        pixels = static_cast<uint64_t>(rectMask(rects, w, h, mask));
    }
    rectVertices.clear();
    const auto emit = [&](const ScreenRect& r) {
        // Clip space; row 0 of the mask is the top.
        const float x0 = 2.0f * static_cast<float>(r.x0) / static_cast<float>(w) - 1.0f;
        const float x1 = 2.0f * static_cast<float>(r.x1) / static_cast<float>(w) - 1.0f;
        const float yTop = 1.0f - 2.0f * static_cast<float>(r.y0) / static_cast<float>(h);
        const float yBottom = 1.0f - 2.0f * static_cast<float>(r.y1) / static_cast<float>(h);
        for (float v : {x0, yBottom, x1, yBottom, x1, yTop, x0, yBottom, x1, yTop, x0, yTop}) rectVertices.push_back(v);
    };
    std::vector<ScreenRect> open, runs;  // open: y0 and the run's x range, y1 not yet known
    for (const uint8_t inside : {uint8_t(1), uint8_t(0)}) {
        if (!inside && !outside) break;
        open.clear();
        for (int y = 0; y <= h; ++y) {
            runs.clear();
            const uint8_t* row = mask.data() + static_cast<size_t>(y) * static_cast<size_t>(w);
            for (int x = 0; y < h && x < w;) {
                if (row[x] != inside) {
                    ++x;
                    continue;
                }
                int x1 = x;
                while (x1 < w && row[x1] == inside) ++x1;
                runs.push_back({x, y, x1, y + 1});
                x = x1;
            }
            // Both lists run left to right without overlaps: a run that continues an open
            // rectangle extends it, every other open rectangle ends at this row.
            size_t i = 0;
            for (ScreenRect& r : runs) {
                for (; i < open.size() && open[i].x0 < r.x0; ++i) emit({open[i].x0, open[i].y0, open[i].x1, y});
                if (i < open.size() && open[i].x0 == r.x0) {
                    if (open[i].x1 == r.x1) r.y0 = open[i].y0;
                    else emit({open[i].x0, open[i].y0, open[i].x1, y});
                    ++i;
                }
            }
            for (; i < open.size(); ++i) emit({open[i].x0, open[i].y0, open[i].x1, y});
            open.swap(runs);
        }
        if (inside) insideVertices = static_cast<GLsizei>(rectVertices.size() / 2);
    }
    if (!rectVao) {
        glGenVertexArrays(1, &rectVao);
        glGenBuffers(1, &rectBuffer);
        glBindVertexArray(rectVao);
        glBindBuffer(GL_ARRAY_BUFFER, rectBuffer);
        glEnableVertexAttribArray(0);
        glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 0, nullptr);
        glBindVertexArray(0);
    }
    glBindBuffer(GL_ARRAY_BUFFER, rectBuffer);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(rectVertices.size() * sizeof(float)), rectVertices.data(), GL_STREAM_DRAW);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    return static_cast<GLsizei>(rectVertices.size() / 2);
}

// A frame into a view's own target (left bound as GL_FRAMEBUFFER, colour and counts
// attached as render() reads them). At the view of one of the last two frames, only the
// pixels the time step can change are drawn, each from its ray's front, and nothing at all
// for a mode without activity; otherwise the least recently used view is primed: drawn
// whole, the fronts stored where a ray can meet activity at some step (the rectangles of
// the bricks visible at any step; the other pixels never change at this view).
GlRenderer::Impl::ReuseResult GlRenderer::Impl::reuseFrame(const RenderSettings& s, bool count) {
    const int w = s.width, h = s.height;
    ReuseResult out;
    for (View& v : views)
        if (v.valid && v.w == w && v.h == h && sameView(v.s, s)) out.view = &v;
    glDisable(GL_SCISSOR_TEST);
    if (out.view) {
        View& v = *out.view;
        out.reused = true;
        v.use = ++viewClock;
        // The pixels where activity is visible at the last frame's step or this one's.
        const bool newStep = v.fronts && s.time != v.s.time;
        std::vector<ScreenRect> visible, rects;
        if (newStep) {
            visible = visibleRects(s);
            rects = v.visible;
            rects.insert(rects.end(), visible.begin(), visible.end());
        }
        glBindFramebuffer(GL_FRAMEBUFFER, v.fbo);
        const GLenum bufs[2] = {GL_COLOR_ATTACHMENT0, count ? GLenum(GL_COLOR_ATTACHMENT1) : GLenum(GL_NONE)};
        glDrawBuffers(2, bufs);
        if (count) {
            // Only the pixels drawn count their samples.
            const float zero[4] = {0, 0, 0, 0};
            glClearBufferfv(GL_COLOR, 1, zero);
        }
        GLsizei vertices = 0;
        if (!rects.empty()) uploadRects(rects, w, h, false, out.pixels, vertices, &v.stored);
        if (vertices > 0) drawFrame(s, count, kFrontResume, &v, 0, vertices);
        else skip->update(s);  // nothing to draw; the stats' visible bricks are this step's
        v.s = s;
        if (newStep) v.visible = std::move(visible);
        return out;
    }
    View& v = views[0].valid && (!views[1].valid || views[1].use < views[0].use) ? views[1] : views[0];
    ensureView(v, w, h);
    v.valid = false;  // until it is drawn
    const bool fronts = sampledParts(*f, s.mode) & kCellActivity;
    const uint64_t all = static_cast<uint64_t>(w) * static_cast<uint64_t>(h);
    // The vertices of the pixels that store fronts, and of the rest; none: all of one kind.
    GLsizei store = 0, total = 0;
    uint64_t storePixels = fronts ? all : 0;
    if (fronts) {
        updateUnionCells(s);
        const std::vector<uint8_t> ever = activityBricks(*f, s, f->unionBounds());
        const std::vector<ScreenRect> rects = changedRects(*f, viewRays(*f, s), w, h, skip->cellSize(), ever, ever);
        storePixels = 0;
        if (!rects.empty()) total = uploadRects(rects, w, h, true, storePixels, store);
        if (rects.empty()) v.stored.assign(all, 0);
        else v.stored = mask;
    }
    if (storePixels > 0) {
        glBindFramebuffer(GL_FRAMEBUFFER, v.storeFbo);
        const GLenum bufs[4] = {GL_COLOR_ATTACHMENT0, count ? GLenum(GL_COLOR_ATTACHMENT1) : GLenum(GL_NONE), GL_COLOR_ATTACHMENT2,
                                GL_COLOR_ATTACHMENT3};
        glDrawBuffers(4, bufs);
        drawFrame(s, count, kFrontStore, nullptr, 0, storePixels == all ? 0 : store);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, v.fbo);
    if (storePixels < all) {
        const GLenum bufs[2] = {GL_COLOR_ATTACHMENT0, count ? GLenum(GL_COLOR_ATTACHMENT1) : GLenum(GL_NONE)};
        glDrawBuffers(2, bufs);
        drawFrame(s, count, kFrontNone, nullptr, store, storePixels == 0 ? 0 : total - store);
    }
    v.s = s;
    v.fronts = fronts;
    v.visible = fronts ? visibleRects(s) : std::vector<ScreenRect>{};
    v.valid = true;
    v.use = ++viewClock;
    out.view = &v;
    out.pixels = all;
    return out;
}

void GlRenderer::render(const RenderSettings& settings, uint8_t* rgba, RenderStats* stats) {
    Impl& m = *impl_;
    const auto start = std::chrono::steady_clock::now();
    const RenderSettings s = resolveSettings(*file_, settings);
    const bool reuse = s.reuse && m.floatTargets;
    Impl::ReuseResult frame;
    frame.pixels = static_cast<uint64_t>(s.width) * static_cast<uint64_t>(s.height);
    if (!reuse) {
        m.ensureTarget(s.width, s.height);
        glBindFramebuffer(GL_FRAMEBUFFER, m.fbo);
        // The counts' attachment only when the program writes it (GLES refuses a draw buffer
        // the fragment shader has no output for).
        const GLenum bufs[2] = {GL_COLOR_ATTACHMENT0, stats ? GLenum(GL_COLOR_ATTACHMENT1) : GLenum(GL_NONE)};
        glDrawBuffers(2, bufs);
    }
#ifndef BOLDCAST_GLES
    glBeginQuery(GL_TIME_ELAPSED, m.renderQuery);
#endif
    if (reuse) frame = m.reuseFrame(s, stats != nullptr);  // leaves the view's target bound, laid out as m.fbo
    else m.drawFrame(s, stats != nullptr);
#ifndef BOLDCAST_GLES
    glEndQuery(GL_TIME_ELAPSED);
#endif
    const size_t w = static_cast<size_t>(s.width), h = static_cast<size_t>(s.height);
    std::vector<uint8_t> rows(w * h * 4);
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glReadPixels(0, 0, s.width, s.height, GL_RGBA, GL_UNSIGNED_BYTE, rows.data());
    // GL's row 0 is the bottom.
    for (size_t y = 0; y < h; ++y) std::memcpy(rgba + y * w * 4, rows.data() + (h - 1 - y) * w * 4, w * 4);
    if (stats) {
        std::vector<float> counts(w * h * 4);
        glReadBuffer(GL_COLOR_ATTACHMENT1);
        glReadPixels(0, 0, s.width, s.height, GL_RGBA, GL_FLOAT, counts.data());
        RenderStats st;
        for (size_t i = 0; i < w * h; ++i) {
            st.rays += counts[4 * i] > 0.0f ? 1 : 0;
            st.samples += static_cast<uint64_t>(counts[4 * i + 1]);
            st.zeroOpacitySamples += static_cast<uint64_t>(counts[4 * i + 2]);
        }
        GLuint64 ns = 0;
#ifndef BOLDCAST_GLES
        glGetQueryObjectui64v(m.renderQuery, GL_QUERY_RESULT, &ns);
#endif
        st.milliseconds = m.wallClock ? std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count()
                                      : static_cast<double>(ns) * 1e-6;
        st.bricksVisibleFraction = m.skip->bricksVisibleFraction();
        st.pixelsRedrawn = frame.pixels;
        st.reused = frame.reused;
        *stats = st;
    }
    glReadBuffer(GL_COLOR_ATTACHMENT0);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    check("reading the image back", m.renderer);
}

}  // namespace boldcast
