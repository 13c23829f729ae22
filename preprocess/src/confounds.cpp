// Confounds tables, strategies, framewise displacement and nuisance regression (boldcast/confounds.h).
#include "boldcast/confounds.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <system_error>

#include "boldcast/design.h"
#include "boldcast/error.h"
#include "boldcast/text.h"

namespace boldcast {

namespace {

bool isBlank(const std::string& s) { return trimSpaces(s).empty(); }

std::string where(size_t line, const std::string& column) { return "line " + std::to_string(line) + ", column " + column; }

// Edit distance, for the close names a missing column's message lists.
size_t editDistance(const std::string& a, const std::string& b) {
    std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        cur[0] = i;
        for (size_t j = 1; j <= b.size(); ++j)
            cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
        std::swap(prev, cur);
    }
    return prev[b.size()];
}

std::string closeNames(const ConfoundsTable& t, const std::string& name) {
    std::vector<std::pair<size_t, std::string>> close;
    for (const std::string& n : t.names) {
        const size_t d = editDistance(n, name);
        const bool shares = n.find(name) != std::string::npos || name.find(n) != std::string::npos;
        if (d <= std::max<size_t>(2, name.size() / 3) || shares) close.emplace_back(shares ? std::min<size_t>(d, 1) : d, n);
    }
    std::stable_sort(close.begin(), close.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    if (close.size() > 6) close.resize(6);
    std::string s;
    for (const auto& c : close) s += (s.empty() ? "" : ", ") + c.second;
    return s;
}

const std::vector<std::string>& motion6Names() {
    static const std::vector<std::string> n = {"trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z"};
    return n;
}

}  // namespace

size_t ConfoundsTable::find(const std::string& name) const {
    const auto it = std::find(names.begin(), names.end(), name);
    return it == names.end() ? npos : static_cast<size_t>(it - names.begin());
}

ConfoundsTable readConfoundsTsv(const std::string& path) {
    const std::vector<std::string> lines = readTableLines(path, "the confounds table");
    size_t h = 0;
    while (h < lines.size() && isBlank(lines[h])) ++h;
    if (h == lines.size()) throw FormatError(path, "", "", "the confounds table is empty: expected a tab-separated header row naming its columns");

    ConfoundsTable t;
    t.path = path;
    t.header = h + 1;
    for (const std::string& raw : splitTabs(lines[h])) {
        const std::string name = trimSpaces(raw);
        if (name.empty())
            throw FormatError(path, where(t.header, "#" + std::to_string(t.names.size() + 1)), "", "the header names no column here");
        const size_t dup = t.find(name);
        if (dup != ConfoundsTable::npos)
            throw FormatError(path, where(t.header, name), "",
                              "the header names this column twice (columns " + std::to_string(dup + 1) + " and " +
                                  std::to_string(t.names.size() + 1) + ")");
        t.names.push_back(name);
    }
    const size_t cols = t.names.size();
    t.columns.assign(cols, {});
    t.missing.assign(cols, {});
    for (size_t i = h + 1; i < lines.size(); ++i) {
        // Blank lines are skipped only at the end (a trailing newline); inside the table a
        // row is a volume, and a missing one would shift every later volume.
        if (isBlank(lines[i]) && std::all_of(lines.begin() + static_cast<std::ptrdiff_t>(i), lines.end(), isBlank)) break;
        const size_t lineNo = i + 1;
        const std::vector<std::string> fields = splitTabs(lines[i]);
        if (fields.size() != cols)
            throw FormatError(path, "line " + std::to_string(lineNo), std::to_string(fields.size()) + " fields",
                              "the header (line " + std::to_string(t.header) + ") has " + std::to_string(cols) +
                                  " tab-separated columns");
        for (size_t c = 0; c < cols; ++c) {
            const std::string text = trimSpaces(fields[c]);
            if (text == "n/a") {
                t.columns[c].push_back(0.0);
                t.missing[c].push_back(true);
                continue;
            }
            double v = 0.0;
            const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
            if (text.empty() || ec != std::errc() || ptr != text.data() + text.size())
                throw FormatError(path, where(lineNo, t.names[c]), text.empty() ? "(empty)" : text, "is not a number (or n/a)");
            if (!std::isfinite(v)) throw FormatError(path, where(lineNo, t.names[c]), text, "must be finite");
            t.columns[c].push_back(v);
            t.missing[c].push_back(false);
        }
        ++t.rows;
    }
    if (t.rows == 0) throw FormatError(path, "", "", "the confounds table has a header but no rows (one a volume)");
    // An n/a cell takes the mean of the column's other values: the regressors are centred
    // before the fit, so a filled cell sits at 0 and pulls the fit neither way at that
    // volume (fMRIPrep's n/a first rows of derivatives, FD and DVARS).
    for (size_t c = 0; c < cols; ++c) {
        double s = 0.0;
        size_t n = 0;
        for (size_t r = 0; r < t.rows; ++r)
            if (!t.missing[c][r]) {
                s += t.columns[c][r];
                ++n;
            }
        const double fill = n ? s / static_cast<double>(n) : 0.0;
        for (size_t r = 0; r < t.rows; ++r)
            if (t.missing[c][r]) t.columns[c][r] = fill;
    }
    return t;
}

const std::vector<std::string>& confoundStrategyNames() {
    static const std::vector<std::string> n = {"motion6", "motion24", "acompcor", "wm-csf"};
    return n;
}

bool isConfoundStrategy(const std::string& name) {
    const auto& n = confoundStrategyNames();
    return std::find(n.begin(), n.end(), name) != n.end();
}

std::vector<std::string> strategyColumns(const std::string& strategy, const ConfoundsTable& table) {
    if (strategy == "motion6") return motion6Names();
    if (strategy == "motion24") {
        std::vector<std::string> out;
        for (const char* suffix : {"", "_derivative1", "_power2", "_derivative1_power2"})
            for (const std::string& m : motion6Names()) out.push_back(m + suffix);
        return out;
    }
    if (strategy == "acompcor") {
        std::vector<std::string> out;
        for (int i = 0; i < 5; ++i) {
            char name[32];
            std::snprintf(name, sizeof name, "a_comp_cor_%02d", i);
            if (table.find(name) != ConfoundsTable::npos) out.push_back(name);
        }
        if (out.empty())
            throw FormatError(table.path, "column a_comp_cor_00", "",
                              "--confound-strategy acompcor: the table has no a_comp_cor_NN columns" +
                                  std::string(closeNames(table, "a_comp_cor").empty() ? "" : " (close: " + closeNames(table, "a_comp_cor") + ")"));
        return out;
    }
    if (strategy == "wm-csf") return {"white_matter", "csf"};
    throw FormatError("--confound-strategy", "", strategy, "expected motion6, motion24, acompcor or wm-csf");
}

std::vector<std::string> selectConfoundColumns(const ConfoundsTable& table, const std::string& strategy,
                                               const std::vector<std::string>& columns) {
    std::vector<std::string> wanted;
    if (!strategy.empty()) wanted = strategyColumns(strategy, table);
    for (const std::string& c : columns)
        if (std::find(wanted.begin(), wanted.end(), c) == wanted.end()) wanted.push_back(c);
    for (const std::string& name : wanted) {
        const size_t c = table.find(name);
        if (c == ConfoundsTable::npos) {
            const std::string close = closeNames(table, name);
            throw FormatError(table.path, "column " + name, "",
                              "the confounds table has no such column (line " + std::to_string(table.header) + " names " +
                                  std::to_string(table.names.size()) + (close.empty() ? " columns, none close)" : " columns; close: " + close + ")"));
        }
        if (std::all_of(table.missing[c].begin(), table.missing[c].end(), [](bool m) { return m; }))
            throw FormatError(table.path, "column " + name, "n/a", "is n/a at every row: it cannot be a regressor");
    }
    return wanted;
}

std::vector<double> framewiseDisplacementFromMotion(const std::vector<std::vector<double>>& m) {
    if (m.size() != 6) throw Error("framewiseDisplacementFromMotion: needs the six motion columns, got " + std::to_string(m.size()));
    const size_t n = m[0].size();
    std::vector<double> fd(n, 0.0);
    for (size_t t = 1; t < n; ++t) {
        double s = 0.0;
        // Rotations in radians become arc lengths on a 50 mm sphere (the cortex's distance from the centre).
        for (size_t k = 0; k < 6; ++k) s += (k < 3 ? 1.0 : 50.0) * std::fabs(m[k][t] - m[k][t - 1]);
        fd[t] = s;
    }
    return fd;
}

bool hasFramewiseDisplacement(const ConfoundsTable& table) {
    if (table.find("framewise_displacement") != ConfoundsTable::npos) return true;
    const auto& m = motion6Names();
    return std::all_of(m.begin(), m.end(), [&](const std::string& n) { return table.find(n) != ConfoundsTable::npos; });
}

std::vector<double> framewiseDisplacement(const ConfoundsTable& table) {
    const size_t fdc = table.find("framewise_displacement");
    if (fdc != ConfoundsTable::npos) {
        std::vector<double> fd = table.columns[fdc];
        // n/a (fMRIPrep's first row: no earlier volume to move from) is no displacement.
        for (size_t r = 0; r < table.rows; ++r)
            if (table.missing[fdc][r]) fd[r] = 0.0;
        return fd;
    }
    std::vector<std::vector<double>> motion;
    for (const std::string& name : motion6Names()) {
        const size_t c = table.find(name);
        if (c == ConfoundsTable::npos)
            throw FormatError(table.path, "column " + name, "",
                              "framewise displacement needs the framewise_displacement column or the six motion columns "
                              "trans_x, trans_y, trans_z, rot_x, rot_y, rot_z");
        motion.push_back(table.columns[c]);
    }
    return framewiseDisplacementFromMotion(motion);
}

NuisanceRegressor::NuisanceRegressor(size_t timepoints, int order, const std::vector<std::vector<double>>& regressors,
                                     const std::vector<std::string>& names, const std::vector<bool>& censored,
                                     const std::string& source)
    : n_(timepoints) {
    if (censored.size() != n_)
        throw Error("NuisanceRegressor: censored has " + std::to_string(censored.size()) + " entries for " + std::to_string(n_) + " volumes");
    weight_.resize(n_);
    for (size_t t = 0; t < n_; ++t) weight_[t] = censored[t] ? 0.0 : 1.0;
    std::vector<std::vector<double>> cols;
    std::vector<std::string> colNames;
    for (int k = 0; k <= order; ++k) {
        std::vector<double> c(n_);
        for (size_t t = 0; t < n_; ++t) {
            const double x = n_ > 1 ? -1.0 + 2.0 * static_cast<double>(t) / static_cast<double>(n_ - 1) : 0.0;
            double p0 = 1.0, p1 = x, pk = k == 0 ? 1.0 : x;  // Bonnet: (j+1) P_{j+1} = (2j+1) x P_j - j P_{j-1}
            for (int j = 1; j < k; ++j) {
                const double jd = j;
                pk = ((2.0 * jd + 1.0) * x * p1 - jd * p0) / (jd + 1.0);
                p0 = p1;
                p1 = pk;
            }
            c[t] = pk;
        }
        cols.push_back(std::move(c));
        colNames.push_back("drift order " + std::to_string(k));
    }
    for (size_t r = 0; r < regressors.size(); ++r) {
        if (regressors[r].size() != n_)
            throw Error("NuisanceRegressor: regressor " + (r < names.size() ? names[r] : std::to_string(r)) + " has " +
                        std::to_string(regressors[r].size()) + " values for " + std::to_string(n_) + " volumes");
        cols.push_back(regressors[r]);
        colNames.push_back(r < names.size() ? names[r] : "regressor " + std::to_string(r));
    }
    cols_ = cols.size();
    const auto dot = [&](const std::vector<double>& a, const double* b) {
        double s = 0.0;
        for (size_t t = 0; t < n_; ++t) s += weight_[t] * a[t] * b[t];
        return s;
    };
    basis_.assign(cols_ * n_, 0.0);
    for (size_t k = 0; k < cols_; ++k) {
        std::vector<double> c = cols[k];
        const double before = std::sqrt(dot(c, c.data()));
        if (!(before > 0.0))
            throw FormatError(source, "regressor " + colNames[k], "0",
                              "is zero at every uncensored volume");
        for (int pass = 0; pass < 2; ++pass)
            for (size_t q = 0; q < k; ++q) {
                const double* b = &basis_[q * n_];
                const double p = dot(c, b);
                for (size_t t = 0; t < n_; ++t) c[t] -= p * b[t];
            }
        const double after = std::sqrt(dot(c, c.data()));
        // Below this the column is a combination of the earlier ones to ~1e-5 of its size.
        if (!(after > 1e-5 * before))
            throw FormatError(source, "regressor " + colNames[k], "",
                              "is (nearly) a linear combination of the drift terms and the regressors before it over the "
                              "uncensored volumes; drop it or lower the drift order");
        for (size_t t = 0; t < n_; ++t) basis_[k * n_ + t] = c[t] / after;
    }
    weighted_.resize(basis_.size());
    for (size_t k = 0; k < cols_; ++k)
        for (size_t t = 0; t < n_; ++t) weighted_[k * n_ + t] = weight_[t] * basis_[k * n_ + t];
}

void NuisanceRegressor::regress(float* series) const {
    std::vector<double> y(series, series + n_);
    // Modified Gram-Schmidt against an orthonormal basis, in double: one pass leaves
    // rounding far below float precision.
    for (size_t k = 0; k < cols_; ++k) {
        const double* b = &basis_[k * n_];
        const double* wb = &weighted_[k * n_];
        // Four independent sums (a fixed order, so reproducible): one chain would wait on each add.
        double s[4] = {0.0, 0.0, 0.0, 0.0};
        size_t t = 0;
        for (; t + 4 <= n_; t += 4)
            for (size_t j = 0; j < 4; ++j) s[j] += wb[t + j] * y[t + j];
        for (; t < n_; ++t) s[0] += wb[t] * y[t];
        const double p = (s[0] + s[1]) + (s[2] + s[3]);
        for (t = 0; t < n_; ++t) y[t] -= p * b[t];
    }
    for (size_t t = 0; t < n_; ++t) series[t] = static_cast<float>(y[t]);
}

void interpolateCensored(float* x, const std::vector<bool>& censored) {
    const size_t n = censored.size();
    size_t prev = n;  // the last uncensored sample seen (n: none yet)
    for (size_t t = 0; t < n; ++t) {
        if (censored[t]) continue;
        if (prev == n) {
            for (size_t u = 0; u < t; ++u) x[u] = x[t];
        } else if (t > prev + 1) {
            const double a = x[prev], b = x[t], span = static_cast<double>(t - prev);
            for (size_t u = prev + 1; u < t; ++u) x[u] = static_cast<float>(a + (b - a) * static_cast<double>(u - prev) / span);
        }
        prev = t;
    }
    if (prev == n) throw Error("interpolateCensored: every sample is censored");
    for (size_t u = prev + 1; u < n; ++u) x[u] = x[prev];
}

}  // namespace boldcast
