#include "boldcast/skip_grid.h"

#include <algorithm>

#include "boldcast/parallel.h"
#include "boldcast/transfer.h"

namespace boldcast {

namespace {

// One separable pass: along `axis`, output cell ci takes the min/max of inputs
// ci·cell .. (ci + 1)·cell, the voxels a trilinear sample in [ci·cell, (ci + 1)·cell)
// reads (clamped to the volume). Parallel over output slices.
template <class Get>
std::vector<bcv::MinMax16> reduceAxis(const std::array<int64_t, 3>& in, int axis, int64_t cells, int cell, Get get) {
    std::array<int64_t, 3> out = in;
    out[static_cast<size_t>(axis)] = cells;
    std::vector<bcv::MinMax16> r(static_cast<size_t>(out[0] * out[1] * out[2]));
    const int64_t stride = axis == 0 ? 1 : (axis == 1 ? in[0] : in[0] * in[1]);
    parallelFor(0, out[2], 1, [&](int64_t z) {
        for (int64_t y = 0; y < out[1]; ++y)
            for (int64_t x = 0; x < out[0]; ++x) {
                int64_t p[3] = {x, y, z};
                const int64_t ci = p[axis];
                const int64_t lo = ci * cell, hi = std::min<int64_t>(in[static_cast<size_t>(axis)] - 1, (ci + 1) * cell);
                p[axis] = lo;
                int64_t i = p[0] + in[0] * (p[1] + in[1] * p[2]);
                bcv::MinMax16 m{0xffff, 0};
                for (int64_t v = lo; v <= hi; ++v, i += stride) {
                    const bcv::MinMax16 a = get(i);
                    m.min = std::min(m.min, a.min);
                    m.max = std::max(m.max, a.max);
                }
                r[static_cast<size_t>(x + out[0] * (y + out[1] * z))] = m;
            }
    });
    return r;
}

// Per level-0 cell, min/max of the voxels a trilinear sample inside it can read: three
// passes, x over the voxels, then y and z over the previous pass.
template <class Q>
std::vector<bcv::MinMax16> cellMinMax(const Q* v, const std::array<int64_t, 3>& n, int cell, const std::array<int64_t, 3>& c) {
    const auto ax = reduceAxis(n, 0, c[0], cell, [&](int64_t i) {
        const uint16_t q = v[i];
        return bcv::MinMax16{q, q};
    });
    const auto ay = reduceAxis({c[0], n[1], n[2]}, 1, c[1], cell, [&](int64_t i) { return ax[static_cast<size_t>(i)]; });
    return reduceAxis({c[0], c[1], n[2]}, 2, c[2], cell, [&](int64_t i) { return ay[static_cast<size_t>(i)]; });
}

// The finest cell edge of at least 2 voxels that divides the brick edge by a power of
// two (16 -> 2). Fine cells skip the most samples; the CPU renderer leaps only from
// empty cells at least CpuRenderer::kDefaultLeapVoxels wide (setLeapVoxels) and steps
// through the narrower ones.
int levelZeroCellSize(int brickSize) {
    int cell = brickSize;
    while (cell % 2 == 0 && cell / 2 >= 2) cell /= 2;
    return cell;
}

}  // namespace

SkipGrid::SkipGrid(const BcvFile& f)
    : f_(f), cell_(levelZeroCellSize(f.bricks().brickSize)), perBrick_(f.bricks().brickSize / cell_) {
    const BrickGrid& g = f.bricks();
    const std::array<int64_t, 3>& n = g.volumeDims;
    std::array<int64_t, 3> c{};
    for (int a = 0; a < 3; ++a) c[a] = (n[a] + cell_ - 1) / cell_;
    dims_.push_back(c);
    while (dims_.back()[0] > 1 || dims_.back()[1] > 1 || dims_.back()[2] > 1) {
        const auto& d = dims_.back();
        dims_.push_back({(d[0] + 1) / 2, (d[1] + 1) / 2, (d[2] + 1) / 2});
    }
    flags_.resize(dims_.size());
    structFlags_.resize(dims_.size());
    for (size_t L = 0; L < dims_.size(); ++L) {
        flags_[L].assign(static_cast<size_t>(dims_[L][0] * dims_[L][1] * dims_[L][2]), 0);
        structFlags_[L] = flags_[L];
    }
    const auto bitsFor = [](int64_t v) {
        int b = 0;
        while ((int64_t(1) << b) < v) ++b;
        return b;
    };
    const int px = bitsFor(c[0] + 1), py = bitsFor(c[1] + 1), pz = bitsFor(c[2] + 1);
    padShiftY_ = px;
    padShiftZ_ = px + py;
    padded0_.assign(size_t(1) << (px + py + pz), 0);
    if (f.hasStructural()) {
        const uint8_t* v = f.structuralVoxels();
        cellRange_ = f.structuralType() == BcvStructuralType::UInt8 ? cellMinMax(v, n, cell_, c)
                                                                     : cellMinMax(reinterpret_cast<const uint16_t*>(v), n, cell_, c);
    }
}

uint8_t sampledParts(const BcvFile& f, int mode) {
    const bool structural = f.hasStructural() && mode != shared::kModeActivity;
    const bool activity = f.timesteps() > 0 && (mode == shared::kModeCombined || mode == shared::kModeActivity);
    return static_cast<uint8_t>((structural ? kCellStructural : 0) | (activity ? kCellActivity : 0));
}

void SkipGrid::update(const RenderSettings& s) {
    update(s, sampledParts(f_, s.mode) & kCellActivity ? f_.stepBounds(s.time) : nullptr);
}

void SkipGrid::update(const RenderSettings& s, const bcv::ActivityBound* bounds) {
    const uint8_t parts = sampledParts(f_, s.mode);
    const bool wantAct = parts & kCellActivity;
    // A structural change recomposes every cell; otherwise only the cells of the bricks
    // whose activity bit flipped (a few per time step) change, and none when none did.
    const bool full = structuralKeyDiffers(s);
    if (full) {
        structuralCells(s, parts & kCellStructural);
        structuralPyramid();
        rememberStructuralKey(s);
    }
    std::vector<uint8_t> brickAct = activityBricks(s, wantAct, bounds);
    std::vector<uint64_t> flipped;
    if (!full) {
        flipped = flippedBricks(brickAct);
        if (flipped.empty()) return;
    }
    brickAct_ = std::move(brickAct);
    ++generation_;
    // Pad cells of the padded level 0 carry exactly the parts the settings sample (never a
    // part the file lacks).
    if (full) {
        padded0_.assign(padded0_.size(), parts);
        ++padGeneration_;
    }
    for (int L = 0; L < levels(); ++L) composeLevel(L, wantAct, full, flipped);
    bricksVisible_ = visibleBrickFraction();
}

// Whether the cached structural flags are of other settings than `s` (or of none yet):
// they depend only on skipping, mode, window and TF, not on the time step.
bool SkipGrid::structuralKeyDiffers(const RenderSettings& s) const {
    return !haveKey_ || keySkip != s.skip || keyMode != s.mode || keyLo != s.windowLo || keyHi != s.windowHi || keyTf != s.tf.table;
}

void SkipGrid::rememberStructuralKey(const RenderSettings& s) {
    haveKey_ = true;
    keySkip = s.skip;
    keyMode = s.mode;
    keyLo = s.windowLo;
    keyHi = s.windowHi;
    keyTf = s.tf.table;
}

// The structural bit of each level-0 cell: whether a sample whose voxels lie in the
// cell's range can have non-zero opacity after the window and TF (MIP / MinIP: whether
// it can rise above / fall below the window). Every cell is flagged when skipping is off.
void SkipGrid::structuralCells(const RenderSettings& s, bool wantStruct) {
    std::vector<uint8_t>& s0 = structFlags_[0];
    std::fill(s0.begin(), s0.end(), uint8_t(0));
    if (!wantStruct) return;
    const size_t cells = s0.size();
    const EmptySpaceTable empty(s.tf);
    const float sScale = static_cast<float>(f_.structuralScale()), sOffset = static_cast<float>(f_.structuralOffset());
    const float winLo = static_cast<float>(s.windowLo), winHi = static_cast<float>(s.windowHi);
    const float winInv = shared::windowInverse(winLo, winHi);
    parallelFor(0, static_cast<int64_t>(cells), 1, [&](int64_t ci) {
        const size_t i = static_cast<size_t>(ci);
        const float lo = sOffset + sScale * static_cast<float>(cellRange_[i].min);
        const float hi = sOffset + sScale * static_cast<float>(cellRange_[i].max);
        bool v;
        if (!s.skip) v = true;
        else if (s.mode == shared::kModeMip) v = hi > winLo;
        else if (s.mode == shared::kModeMinIp) v = lo < winHi;
        else {
            // Widened by one entry: interpolation rounding may step one ulp outside [lo, hi].
            const int i0 = shared::tableIndex(shared::windowValue(lo, winLo, winInv)) - 1;
            const int i1 = shared::tableIndex(shared::windowValue(hi, winLo, winInv)) + 1;
            v = !empty.allZero(i0, i1);
        }
        s0[i] = v ? kCellStructural : 0;
    });
}

// The structural bits of the levels above 0: a cell is flagged when any of its (up to
// eight) children is.
void SkipGrid::structuralPyramid() {
    for (size_t L = 1; L < dims_.size(); ++L) {
        const auto& cd = dims_[L - 1];
        const auto& pd = dims_[L];
        std::vector<uint8_t>& parent = structFlags_[L];
        const std::vector<uint8_t>& child = structFlags_[L - 1];
        parallelFor(0, pd[2], 1, [&](int64_t z) {
            for (int64_t y = 0; y < pd[1]; ++y)
                for (int64_t x = 0; x < pd[0]; ++x) {
                    uint8_t b = 0;
                    for (int64_t zz = 2 * z; zz <= std::min(2 * z + 1, cd[2] - 1); ++zz)
                        for (int64_t yy = 2 * y; yy <= std::min(2 * y + 1, cd[1] - 1); ++yy)
                            for (int64_t xx = 2 * x; xx <= std::min(2 * x + 1, cd[0] - 1); ++xx)
                                b |= child[static_cast<size_t>(xx + cd[0] * (yy + cd[1] * zz))];
                    parent[static_cast<size_t>(x + pd[0] * (y + pd[1] * z))] = b;
                }
        });
    }
}

std::vector<uint8_t> activityBricks(const BcvFile& f, const RenderSettings& s, const bcv::ActivityBound* ab) {
    const BrickGrid& g = f.bricks();
    std::vector<uint8_t> brickAct(g.count(), 0);
    // Slightly below the thresholds: a trilinear sample may round an ulp past its corners' bound.
    const float thrPos = static_cast<float>(s.thresholdPos) * (1.0f - 1e-5f), thrNeg = static_cast<float>(s.thresholdNeg) * (1.0f - 1e-5f);
    for (uint64_t b = 0; b < g.count(); ++b) brickAct[b] = (ab[b].posMax >= thrPos || -ab[b].negMin >= thrNeg) ? kCellActivity : 0;
    return brickAct;
}

// The activity bit of each brick of the file under `bounds` (every brick when skipping is
// off, none when the settings sample no activity).
std::vector<uint8_t> SkipGrid::activityBricks(const RenderSettings& s, bool wantAct, const bcv::ActivityBound* bounds) const {
    if (!wantAct) return std::vector<uint8_t>(f_.bricks().count(), 0);
    if (!s.skip) return std::vector<uint8_t>(f_.bricks().count(), kCellActivity);
    return boldcast::activityBricks(f_, s, bounds);
}

// The bricks whose activity bit differs from the cached one.
std::vector<uint64_t> SkipGrid::flippedBricks(const std::vector<uint8_t>& brickAct) const {
    std::vector<uint64_t> flipped;
    for (uint64_t b = 0; b < f_.bricks().count(); ++b)
        if (brickAct[b] != brickAct_[b]) flipped.push_back(b);
    return flipped;
}

// The level whose cells are as large as bricks (a volume smaller than a brick runs out
// of levels first, then the top level).
int SkipGrid::brickLevel() const {
    int lb = 0;
    while ((1 << lb) < perBrick_ && lb + 1 < levels()) ++lb;
    return lb;
}

// Level L's flags: its structural bits, and the activity bits of the bricks it overlaps;
// level 0's go into the padded level 0 too. A level-L cell spans 2^L level-0 cells; the
// file's bricks are voxel-centred ([b·B − ½, (b+1)·B − ½)), so a cell ending on a brick
// boundary also reaches half a voxel into the next brick, whose bit it takes too. Every
// cell when `full`, else (below the brick level) only those the flipped bricks reach.
void SkipGrid::composeLevel(int L, bool wantAct, bool full, const std::vector<uint64_t>& flipped) {
    const BrickGrid& g = f_.bricks();
    const int lb = brickLevel();
    const auto brickRange = [&](int a, int64_t ci, int64_t& lo, int64_t& hi) {
        const int64_t first = ci << L, end = (ci + 1) << L;  // level-0 cells [first, end)
        lo = first / perBrick_;
        hi = std::min((end % perBrick_ == 0 ? end / perBrick_ : (end - 1) / perBrick_), g.bricks[a] - 1);
    };
    auto padIndex = [&](int64_t x, int64_t y, int64_t z) { return static_cast<size_t>(x | (y << padShiftY_) | (z << padShiftZ_)); };
    const auto& d = dims_[static_cast<size_t>(L)];
    const std::vector<uint8_t>& sf = structFlags_[static_cast<size_t>(L)];
    std::vector<uint8_t>& out = flags_[static_cast<size_t>(L)];
    auto compose = [&](int64_t x, int64_t y, int64_t z) {
        const size_t i = static_cast<size_t>(x + d[0] * (y + d[1] * z));
        uint8_t b = sf[i];
        if (wantAct) {
            int64_t lo[3], hi[3];
            brickRange(0, x, lo[0], hi[0]);
            brickRange(1, y, lo[1], hi[1]);
            brickRange(2, z, lo[2], hi[2]);
            for (int64_t bz = lo[2]; bz <= hi[2] && !(b & kCellActivity); ++bz)
                for (int64_t by = lo[1]; by <= hi[1]; ++by)
                    for (int64_t bx = lo[0]; bx <= hi[0]; ++bx) b |= brickAct_[g.index(bx, by, bz)];
        }
        out[i] = b;
        if (L == 0) padded0_[padIndex(x, y, z)] = b;
    };
    if (full || L >= lb) {
        parallelFor(0, d[2], 1, [&](int64_t z) {
            for (int64_t y = 0; y < d[1]; ++y)
                for (int64_t x = 0; x < d[0]; ++x) compose(x, y, z);
        });
        return;
    }
    // The cells of each flipped brick, and those of the bricks just below it on each
    // axis (their last cells reach into it).
    const int64_t span = int64_t(1) << (lb - L);  // cells of this level per brick edge
    for (const uint64_t fb : flipped) {
        const int64_t bx = static_cast<int64_t>(fb % static_cast<uint64_t>(g.bricks[0]));
        const int64_t by = static_cast<int64_t>((fb / static_cast<uint64_t>(g.bricks[0])) % static_cast<uint64_t>(g.bricks[1]));
        const int64_t bz = static_cast<int64_t>(fb / static_cast<uint64_t>(g.bricks[0] * g.bricks[1]));
        for (int64_t z = std::max<int64_t>(0, bz * span - 1); z < std::min((bz + 1) * span, d[2]); ++z)
            for (int64_t y = std::max<int64_t>(0, by * span - 1); y < std::min((by + 1) * span, d[1]); ++y)
                for (int64_t x = std::max<int64_t>(0, bx * span - 1); x < std::min((bx + 1) * span, d[0]); ++x) compose(x, y, z);
    }
}

// The fraction of the file's bricks with any flagged cell: the flagged cells of the brick level.
double SkipGrid::visibleBrickFraction() const {
    const BrickGrid& g = f_.bricks();
    const std::vector<uint8_t>& level = flags_[static_cast<size_t>(brickLevel())];
    const auto visible = std::count_if(level.begin(), level.end(), [](uint8_t b) { return b != 0; });
    return g.count() ? static_cast<double>(visible) / static_cast<double>(g.count()) : 0.0;
}

void emptyLevels(const SkipGrid& grid, const std::vector<std::vector<uint8_t>>& flags, uint8_t mask,
                 std::vector<std::vector<int8_t>>& out, int lowest) {
    const int levels = grid.levels();
    out.resize(static_cast<size_t>(levels));
    for (int L = levels - 1; L >= lowest; --L) {
        const auto& d = grid.dims(L);
        const uint8_t* g = flags[static_cast<size_t>(L)].data();
        std::vector<int8_t>& e = out[static_cast<size_t>(L)];
        e.resize(static_cast<size_t>(d[0] * d[1] * d[2]));
        const bool top = L + 1 == levels;
        const auto& ud = top ? d : grid.dims(L + 1);
        const int8_t level = static_cast<int8_t>(L);
        parallelFor(0, d[2], 1, [&](int64_t z) {
            for (int64_t y = 0; y < d[1]; ++y) {
                const size_t row = static_cast<size_t>(d[0] * (y + d[1] * z));
                const int8_t* up = top ? nullptr : out[static_cast<size_t>(L + 1)].data() + ud[0] * ((y >> 1) + ud[1] * (z >> 1));
                for (int64_t x = 0; x < d[0]; ++x) {
                    const int8_t parent = top ? int8_t(-1) : up[x >> 1];
                    e[row + static_cast<size_t>(x)] = parent >= 0 ? parent : ((g[row + static_cast<size_t>(x)] & mask) ? int8_t(-1) : level);
                }
            }
        });
    }
}

const uint8_t* SkipGrid::paddedCodes() {
    if (codesGeneration_ == generation_) return codes_.data();
    // Pad cells keep their flags (every part sampled): copied only when update() reset them.
    if (codesPadGeneration_ != padGeneration_) {
        codes_ = padded0_;
        codesPadGeneration_ = padGeneration_;
    }
    // The levels above 0, then level 0 straight into the codes (its cells are the bulk).
    const auto& d = dims_[0];
    const std::vector<uint8_t>& f = flags_[0];
    const bool above = levels() > 1;
    if (above) emptyLevels(*this, flags_, kCellStructural | kCellActivity, emptyScratch_, 1);
    parallelFor(0, d[2], 1, [&](int64_t z) {
        for (int64_t y = 0; y < d[1]; ++y) {
            const int8_t* up = above ? emptyScratch_[1].data() + dims_[1][0] * ((y >> 1) + dims_[1][1] * (z >> 1)) : nullptr;
            const uint8_t* row = f.data() + d[0] * (y + d[1] * z);
            uint8_t* out = codes_.data() + ((y << padShiftY_) | (z << padShiftZ_));
            for (int64_t x = 0; x < d[0]; ++x) {
                const int8_t parent = up ? up[x >> 1] : int8_t(-1);
                out[x] = parent >= 0 ? static_cast<uint8_t>(shared::emptyCellCode(parent))
                                     : (row[x] ? row[x] : static_cast<uint8_t>(shared::emptyCellCode(0)));
            }
        }
    });
    codesGeneration_ = generation_;
    return codes_.data();
}

}  // namespace boldcast
