// Empty-space skipping for one .bcv file, shared by every backend: which cells
// of the brick space can hold a sample of non-zero opacity under given render
// settings, from fine cells up to one root cell.
//
// The file's bricks (16³ voxels by default) are too coarse to skip the air and
// scalp-to-brain gaps of a head: a 16³ brick with one bright voxel in its apron
// is visible everywhere. The renderer therefore keeps its own finer min-max
// cells, computed once when the file is opened (one pass over the mapped
// structural voxels). Cells are aligned to voxel
// indices: cell c spans [c·S, (c+1)·S) of index space on each axis (cell 0 also
// the volume box's outer half voxel below 0), where a trilinear sample reads
// voxels c·S .. (c+1)·S, so a cell's range over those bounds every sample whose
// position lies in the cell. The cell edge divides the brick edge; a cell's
// activity bit covers every brick whose voxel-centred box it reaches (its own,
// and the next one up when the cell ends on a brick boundary).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "boldcast/bcv.h"
#include "boldcast/raycast.h"

namespace boldcast {

// Flags of one cell: bit 0 when the structural part of a sample in it can be
// non-zero, bit 1 when the activity part can.
constexpr uint8_t kCellStructural = 1, kCellActivity = 2;

// The parts a mode samples in a file (the flags every sample classifies without skipping):
// structural unless activity-only or the file has none, activity in combined and
// activity modes of a file that has it.
uint8_t sampledParts(const BcvFile& file, int mode);

// Per brick of the file, kCellActivity where `bounds` (a step's, or the union over the
// run) reach the resolved settings' thresholds, whatever the settings say of skipping:
// the rule by which a cell takes a brick's activity bit. A brick without it has no
// sample of visible activity.
std::vector<uint8_t> activityBricks(const BcvFile& file, const RenderSettings& resolvedSettings, const bcv::ActivityBound* bounds);

class SkipGrid;

// Per cell of every level from `lowest` up of `flags` (one vector per level, laid out
// as the grid's own), the level of the largest cell holding it with no bit of `mask`
// set, or -1 when its own cell has one: top-down, one pass per level. A backend may
// pass a copy of the grid's flags of its own (the GL's, dilated for MIP).
void emptyLevels(const SkipGrid& grid, const std::vector<std::vector<uint8_t>>& flags, uint8_t mask,
                 std::vector<std::vector<int8_t>>& out, int lowest = 0);

class SkipGrid {
public:
    explicit SkipGrid(const BcvFile& file);

    // Voxels per cell edge at level 0; level L cells have cellSize() << L.
    // Cell c of a level spans [c·size, (c + 1)·size) in index space.
    int cellSize() const { return cell_; }
    // Recomputes the flags for resolved settings (every bit set everywhere when
    // skipping is off: the brute-force reference classifies every sample). The
    // structural part is recomputed only when mode, window or TF change, the rest
    // only when the activity bits of the bricks change.
    void update(const RenderSettings& resolvedSettings);
    // The same with the activity bounds given (the union over the run: the cells where
    // activity can ever be visible) instead of those of the settings' time step.
    void update(const RenderSettings& resolvedSettings, const bcv::ActivityBound* bounds);

    // Changes whenever update() changed any flag (so that a backend's copy of them can
    // be refreshed only then).
    uint64_t generation() const { return generation_; }

    int levels() const { return static_cast<int>(flags_.size()); }
    const std::array<int64_t, 3>& dims(int level) const { return dims_[static_cast<size_t>(level)]; }
    const std::vector<uint8_t>& flags(int level) const { return flags_[static_cast<size_t>(level)]; }
    const std::vector<std::vector<uint8_t>>& allFlags() const { return flags_; }  // every level's, for emptyLevels
    // Fraction of the file's bricks holding at least one flagged cell.
    double bricksVisibleFraction() const { return bricksVisible_; }
    // Level 0 again, padded to power-of-two dims with cells beyond the volume's flagged
    // for every part the settings sample,
    // so that a sample's cell index is (cx | cy << shiftY | cz << shiftZ) with no
    // clamping: a sample inside the volume box, off by rounding, lands in a flagged
    // pad cell and is classified normally.
    const uint8_t* paddedLevel0() const { return padded0_.data(); }
    // The padded level 0 as codes (render_shared.h's emptyCellCode): a flagged cell's
    // flags, an empty cell's largest empty level, so that a leap needs one fetch.
    // Computed on first use after a change of the flags (not every backend reads them).
    const uint8_t* paddedCodes();
    int paddedShiftY() const { return padShiftY_; }
    int paddedShiftZ() const { return padShiftZ_; }
    int64_t paddedDimZ() const { return static_cast<int64_t>(padded0_.size() >> padShiftZ_); }

private:
    // The parts of update(), in the order it runs them.
    bool structuralKeyDiffers(const RenderSettings& s) const;
    void structuralCells(const RenderSettings& s, bool wantStruct);
    void structuralPyramid();
    void rememberStructuralKey(const RenderSettings& s);
    std::vector<uint8_t> activityBricks(const RenderSettings& s, bool wantAct, const bcv::ActivityBound* bounds) const;
    std::vector<uint64_t> flippedBricks(const std::vector<uint8_t>& brickAct) const;
    int brickLevel() const;
    void composeLevel(int L, bool wantAct, bool full, const std::vector<uint64_t>& flipped);
    double visibleBrickFraction() const;

    const BcvFile& f_;
    // Both derived from the file's brick edge by the constructor (levelZeroCellSize in skip_grid.cpp).
    const int cell_;      // voxels per level-0 cell edge
    const int perBrick_;  // level-0 cells per brick edge
    std::vector<bcv::MinMax16> cellRange_;  // level-0 structural min/max (quantized) of the voxels a sample reads
    std::vector<std::vector<uint8_t>> structFlags_;  // cached structural bits per level
    std::vector<uint8_t> brickAct_;                  // cached activity bit per file brick
    // Key of the cached structural flags.
    bool haveKey_ = false, keySkip = false;
    int keyMode = -1;
    double keyLo = 0, keyHi = 0;
    std::vector<float> keyTf;
    std::vector<std::array<int64_t, 3>> dims_;
    std::vector<std::vector<uint8_t>> flags_;
    double bricksVisible_ = 0.0;
    uint64_t generation_ = 0;
    std::vector<uint8_t> padded0_;
    uint64_t padGeneration_ = 0;  // counts update()'s resets of the pad cells
    std::vector<uint8_t> codes_;
    uint64_t codesGeneration_ = ~uint64_t(0), codesPadGeneration_ = ~uint64_t(0);
    std::vector<std::vector<int8_t>> emptyScratch_;
    int padShiftY_ = 0, padShiftZ_ = 0;
};

}  // namespace boldcast
