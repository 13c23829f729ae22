// Confounds for `boldcast prep` (docs/prep.md, "Confounds and censoring"): fMRIPrep's
// desc-confounds_timeseries.tsv, the named strategies over its column names, framewise
// displacement, and the least-squares removal of nuisance regressors over the uncensored
// volumes.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace boldcast {

// A confounds table: one column per regressor, one row per acquired volume.
struct ConfoundsTable {
    std::string path;
    std::vector<std::string> names;
    // columns[c][row]; an n/a cell holds the mean of the column's other values (0 when
    // the column is all n/a).
    std::vector<std::vector<double>> columns;
    std::vector<std::vector<bool>> missing;  // missing[c][row]: the cell was n/a
    size_t rows = 0;
    size_t header = 1;  // the header's line number in the file

    // The column's index, or npos.
    size_t find(const std::string& name) const;
    static constexpr size_t npos = static_cast<size_t>(-1);
};

// Reads a tab-separated table with a header row (BIDS TSV; a UTF-8 byte order mark and
// CRLF line ends are accepted). Errors are boldcast::FormatError naming the file, the
// line, the column and the value: a non-numeric or non-finite cell, a ragged row, a
// duplicate column name, an empty file or a table with a header but no rows.
ConfoundsTable readConfoundsTsv(const std::string& path);

// The strategies and their fMRIPrep column names.
bool isConfoundStrategy(const std::string& name);
const std::vector<std::string>& confoundStrategyNames();  // motion6, motion24, acompcor, wm-csf
// The columns `strategy` selects in `table`: motion6 = trans_x..rot_z; motion24 = those,
// their _derivative1, _power2 and _derivative1_power2 (Friston 24); acompcor = the first
// five of a_comp_cor_00.. that exist (an error when none does); wm-csf = white_matter, csf.
std::vector<std::string> strategyColumns(const std::string& strategy, const ConfoundsTable& table);

// The regressors of a run: the strategy's columns (when given) then the named ones, in
// order, each once. A missing column is an error naming the file and the column and
// listing close names; a selected column that is n/a at every row is an error too.
std::vector<std::string> selectConfoundColumns(const ConfoundsTable& table, const std::string& strategy,
                                               const std::vector<std::string>& columns);

// Power et al. (2012) framewise displacement, one per row, mm: the table's
// framewise_displacement column when it has one (its n/a first row is 0), else
// |Δtrans_x| + |Δtrans_y| + |Δtrans_z| + 50 mm · (|Δrot_x| + |Δrot_y| + |Δrot_z|), with the
// rotations in radians (arc length on a 50 mm sphere) and FD of the first row 0.
// Errors when neither the column nor all six motion columns are there.
std::vector<double> framewiseDisplacement(const ConfoundsTable& table);
// Whether framewiseDisplacement can work on `table` (it has the column or the six motion columns).
bool hasFramewiseDisplacement(const ConfoundsTable& table);
std::vector<double> framewiseDisplacementFromMotion(const std::vector<std::vector<double>>& motion6);

// Removes, by least squares over the volumes not censored, a Legendre polynomial of the
// given order (order < 0: none) and the given regressors from a series, leaving the
// residual at every volume (the censored ones included: the fit's prediction there is
// subtracted too). The columns are orthonormalised (modified Gram-Schmidt, twice) in
// double over the uncensored rows; a column that is (nearly) a combination of the others
// is an error naming it.
class NuisanceRegressor {
public:
    NuisanceRegressor(size_t timepoints, int order, const std::vector<std::vector<double>>& regressors,
                      const std::vector<std::string>& names, const std::vector<bool>& censored,
                      const std::string& source = "nuisance regression");  // the file messages name
    void regress(float* series) const;
    size_t columns() const { return cols_; }

private:
    size_t n_ = 0, cols_ = 0;
    std::vector<double> basis_;  // cols x n: orthonormal over the uncensored rows, extended to all rows
    std::vector<double> weight_;    // 1 for an uncensored row, 0 for a censored one
    std::vector<double> weighted_;  // basis_ times weight_: the projections' inner products
};

// Replaces the censored samples of a series by linear interpolation between the nearest
// uncensored samples on either side (the nearest one's value before the first or after
// the last). At least one sample must be uncensored.
void interpolateCensored(float* series, const std::vector<bool>& censored);

}  // namespace boldcast
