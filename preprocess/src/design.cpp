// Task designs: BIDS events tables, SPM's canonical HRF, and per-voxel OLS.
#include "boldcast/design.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include "least_squares.h"
#include "boldcast/error.h"
#include "boldcast/text.h"

namespace boldcast {

namespace {

// Human-readable number for messages: 0.72, 864 (not 863.99999999999989).
std::string fmt(double v) {
    std::ostringstream s;
    s.precision(10);
    s << v;
    return s.str();
}

// Gamma probability density with the given shape and unit scale, at x >= 0.
double gammaPdf(double x, double shape) {
    if (x <= 0.0) return 0.0;  // shape > 1 for both HRF terms: the density is 0 at 0
    return std::exp((shape - 1.0) * std::log(x) - x - std::lgamma(shape));
}

// ---- events.tsv ------------------------------------------------------------

bool isBlank(const std::string& s) {
    return std::all_of(s.begin(), s.end(), [](char c) { return c == ' ' || c == '\t' || c == '\r'; });
}

std::string lineField(size_t line, const std::string& column) {
    return "line " + std::to_string(line) + ", column " + column;
}

// A hint for the most common cause of a one-column header or a ragged row.
std::string separatorHint(const std::string& text) {
    if (text.find('\t') == std::string::npos &&
        (text.find(',') != std::string::npos || text.find(' ') != std::string::npos))
        return " (the table must be tab separated; this line has no tabs but has commas or spaces)";
    return "";
}

// Parses a whole field as a finite, non-negative number of seconds. Surrounding
// spaces are tolerated; anything else after the number is an error.
double parseSeconds(const std::string& path, size_t line, const std::string& column,
                    const std::string& raw) {
    const std::string text = trimSpaces(raw);
    const std::string field = lineField(line, column);
    if (text.empty()) throw FormatError(path, field, "", "is empty: expected a number of seconds");
    if (text == "n/a")
        throw FormatError(path, field, text,
                          "every event needs a numeric " + column + " (BIDS n/a is not allowed here)");
    double v = 0.0;
    const char* first = text.data();
    const char* last = text.data() + text.size();
    const auto [ptr, ec] = std::from_chars(first, last, v);
    if (ec == std::errc::result_out_of_range)
        throw FormatError(path, field, text, "is out of the range of a double");
    if (ec != std::errc() || ptr != last)
        throw FormatError(path, field, text, "is not a number of seconds");
    if (!std::isfinite(v)) throw FormatError(path, field, text, "must be finite");
    if (v < 0.0) throw FormatError(path, field, text, "must not be negative");
    return v;
}

// ---- design ----------------------------------------------------------------

// Checks one event's numbers (events may come from code, not only a file).
void checkEvent(const Event& e, size_t index, const std::string& eventsPath) {
    const std::string where =
        e.line > 0 ? "line " + std::to_string(e.line) : "event #" + std::to_string(index + 1);
    if (!std::isfinite(e.onset) || e.onset < 0.0)
        throw FormatError(eventsPath, where + ", column onset", fmt(e.onset), "must be finite and not negative");
    if (!std::isfinite(e.duration) || e.duration < 0.0)
        throw FormatError(eventsPath, where + ", column duration", fmt(e.duration),
                          "must be finite and not negative");
}

// Orthonormal discrete Legendre drift columns 0..order over n volumes:
// P_k(x) at x = -1..1, then Gram-Schmidt (twice, for accuracy) and unit norm,
// so column 0 is the constant 1/sqrt(n) and each column's last value is positive.
std::vector<std::vector<double>> legendreDrift(size_t n, int order) {
    std::vector<std::vector<double>> cols;
    for (int k = 0; k <= order; ++k) {
        std::vector<double> c(n);
        for (size_t t = 0; t < n; ++t) {
            const double x = n > 1 ? -1.0 + 2.0 * static_cast<double>(t) / static_cast<double>(n - 1) : 0.0;
            // Bonnet's recursion: (j+1) P_{j+1} = (2j+1) x P_j - j P_{j-1}.
            double p0 = 1.0, p1 = x;
            double pk = k == 0 ? p0 : p1;
            for (int j = 1; j < k; ++j) {
                const double jd = static_cast<double>(j);
                const double p2 = ((2.0 * jd + 1.0) * x * p1 - jd * p0) / (jd + 1.0);
                p0 = p1;
                p1 = p2;
                pk = p2;
            }
            c[t] = pk;
        }
        for (int pass = 0; pass < 2; ++pass) {
            for (const auto& q : cols) {
                double dot = 0.0;
                for (size_t t = 0; t < n; ++t) dot += q[t] * c[t];
                for (size_t t = 0; t < n; ++t) c[t] -= dot * q[t];
            }
        }
        double norm = 0.0;
        for (double v : c) norm += v * v;
        norm = std::sqrt(norm);
        for (double& v : c) v /= norm;
        cols.push_back(std::move(c));
    }
    return cols;
}

std::string columnName(const Design& d, size_t c) {
    if (c < d.taskCount && c < d.taskNames.size()) return "'" + d.taskNames[c] + "'";
    if (c >= d.taskCount) return "drift order " + std::to_string(c - d.taskCount);
    return "column " + std::to_string(c);
}

// Σ (y[t] - m) or Σ (y[t] - m)², with four accumulators (independent add
// chains; a fixed order, so reproducible).
inline double sumCentred(const float* y, double m, size_t n, bool squared) {
    double s[4] = {0.0, 0.0, 0.0, 0.0};
    size_t t = 0;
    if (squared) {
        for (; t + 4 <= n; t += 4)
            for (size_t j = 0; j < 4; ++j) {
                const double v = static_cast<double>(y[t + j]) - m;
                s[j] += v * v;
            }
        for (; t < n; ++t) {
            const double v = static_cast<double>(y[t]) - m;
            s[0] += v * v;
        }
    } else {
        for (; t + 4 <= n; t += 4)
            for (size_t j = 0; j < 4; ++j) s[j] += static_cast<double>(y[t + j]) - m;
        for (; t < n; ++t) s[0] += static_cast<double>(y[t]) - m;
    }
    return (s[0] + s[1]) + (s[2] + s[3]);
}

// out[r] = Σ_t A[r·n + t]·(y[t] - m) for `rows` rows of A (rows <= 4): each
// centred sample is converted once and feeds up to eight independent chains,
// two per row. The summation order is fixed, so results are reproducible.
inline void matvecCentred(const double* A, size_t rows, const float* y, double m, size_t n, double* out) {
    const double* r0 = A;
    const double* r1 = rows > 1 ? A + n : A;
    const double* r2 = rows > 2 ? A + 2 * n : A;
    const double* r3 = rows > 3 ? A + 3 * n : A;
    double a0 = 0.0, a1 = 0.0, a2 = 0.0, a3 = 0.0, b0 = 0.0, b1 = 0.0, b2 = 0.0, b3 = 0.0;
    size_t t = 0;
    for (; t + 2 <= n; t += 2) {
        const double y0 = static_cast<double>(y[t]) - m, y1 = static_cast<double>(y[t + 1]) - m;
        a0 += r0[t] * y0;
        b0 += r0[t + 1] * y1;
        a1 += r1[t] * y0;
        b1 += r1[t + 1] * y1;
        a2 += r2[t] * y0;
        b2 += r2[t + 1] * y1;
        a3 += r3[t] * y0;
        b3 += r3[t + 1] * y1;
    }
    if (t < n) {
        const double y0 = static_cast<double>(y[t]) - m;
        a0 += r0[t] * y0;
        a1 += r1[t] * y0;
        a2 += r2[t] * y0;
        a3 += r3[t] * y0;
    }
    const double sums[4] = {a0 + b0, a1 + b1, a2 + b2, a3 + b3};
    for (size_t r = 0; r < rows; ++r) out[r] = sums[r];
}

}  // namespace

std::vector<std::string> readTableLines(const std::string& path, const std::string& what) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw IoError(path, "cannot open " + what + ": " + std::strerror(errno));
    std::string content((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) throw IoError(path, "read failed");
    if (content.size() >= 3 && static_cast<unsigned char>(content[0]) == 0xEF &&
        static_cast<unsigned char>(content[1]) == 0xBB && static_cast<unsigned char>(content[2]) == 0xBF)
        content.erase(0, 3);  // UTF-8 byte order mark
    std::vector<std::string> lines;
    for (size_t start = 0; start < content.size();) {
        size_t nl = content.find('\n', start);
        if (nl == std::string::npos) nl = content.size();
        std::string l = content.substr(start, nl - start);
        if (!l.empty() && l.back() == '\r') l.pop_back();
        lines.push_back(std::move(l));
        start = nl + 1;
    }
    return lines;
}

std::vector<Event> readEventsTsv(const std::string& path) {
    const std::vector<std::string> lines = readTableLines(path, "the events table");
    size_t headerIndex = 0;
    while (headerIndex < lines.size() && isBlank(lines[headerIndex])) ++headerIndex;
    if (headerIndex == lines.size())
        throw FormatError(path, "", "",
                          "the events table is empty: expected a tab-separated header row naming onset and duration");
    const size_t headerLine = headerIndex + 1;
    const std::vector<std::string> header = splitTabs(lines[headerIndex]);
    const size_t npos = std::numeric_limits<size_t>::max();
    size_t onsetCol = npos, durationCol = npos, typeCol = npos;
    for (size_t c = 0; c < header.size(); ++c) {
        const std::string name = trimSpaces(header[c]);
        size_t* slot = name == "onset" ? &onsetCol : name == "duration" ? &durationCol
                                                   : name == "trial_type" ? &typeCol : nullptr;
        if (!slot) continue;
        if (*slot != npos)
            throw FormatError(path, lineField(headerLine, name), "",
                              "the header names this column twice (columns " + std::to_string(*slot + 1) + " and " +
                                  std::to_string(c + 1) + ")");
        *slot = c;
    }
    for (const auto& [col, name] : {std::pair<size_t, const char*>{onsetCol, "onset"}, {durationCol, "duration"}}) {
        if (col == npos)
            throw FormatError(path, lineField(headerLine, name), "",
                              "the header row has no '" + std::string(name) +
                                  "' column; BIDS events tables need onset and duration" +
                                  separatorHint(lines[headerIndex]));
    }

    std::vector<Event> events;
    for (size_t i = headerIndex + 1; i < lines.size(); ++i) {
        if (isBlank(lines[i])) continue;
        const size_t lineNo = i + 1;
        const std::vector<std::string> fields = splitTabs(lines[i]);
        if (fields.size() != header.size())
            throw FormatError(path, "line " + std::to_string(lineNo), std::to_string(fields.size()) + " fields",
                              "the header (line " + std::to_string(headerLine) + ") has " +
                                  std::to_string(header.size()) + " tab-separated columns" +
                                  separatorHint(lines[i]));
        Event e;
        e.onset = parseSeconds(path, lineNo, "onset", fields[onsetCol]);
        e.duration = parseSeconds(path, lineNo, "duration", fields[durationCol]);
        if (typeCol != npos) e.trialType = trimSpaces(fields[typeCol]);
        e.line = lineNo;
        events.push_back(std::move(e));
    }
    return events;
}

std::vector<double> canonicalHrf(double dt) {
    // spm_hrf's defaults: p = [6 16 1 1 6 0 32] (peak shape, undershoot shape,
    // their scales, peak/undershoot ratio, onset, length), sampled at
    // t = 0, dt, 2dt, ... up to ceil(32/dt)·dt, normalised to unit sum.
    if (!(dt > 0.0) || !std::isfinite(dt) || dt < 1e-4 || dt > 32.0)
        throw FormatError("canonical HRF", "dt", fmt(dt), "the sampling step must be in [1e-4, 32] s");
    const double lengthSeconds = 32.0;
    const size_t samples = static_cast<size_t>(std::ceil(lengthSeconds / dt - 1e-9)) + 1;
    std::vector<double> h(samples);
    double sum = 0.0;
    for (size_t i = 0; i < samples; ++i) {
        const double t = static_cast<double>(i) * dt;
        h[i] = gammaPdf(t, 6.0) - gammaPdf(t, 16.0) / 6.0;
        sum += h[i];
    }
    for (double& v : h) v /= sum;
    return h;
}

Design buildDesign(const std::vector<Event>& events, size_t timepoints, double trSeconds, int driftOrder,
                   const std::string& eventsPath) {
    if (timepoints == 0) throw FormatError(eventsPath, "timepoints", "0", "the run has no volumes");
    if (!std::isfinite(trSeconds) || !(trSeconds > 0.0))
        throw FormatError(eventsPath, "TR", fmt(trSeconds), "the repetition time must be a positive number of seconds");
    if (driftOrder < 0 || static_cast<size_t>(driftOrder) >= timepoints)
        throw FormatError(eventsPath, "drift order", std::to_string(driftOrder),
                          "must be 0 (constant only) .. " + std::to_string(timepoints - 1) + " for " +
                              std::to_string(timepoints) + " volumes");
    if (events.empty())
        throw FormatError(eventsPath, "", "", "no events: the task design needs at least one event row");

    const double runSeconds = static_cast<double>(timepoints) * trSeconds;
    const std::string runText = "(" + std::to_string(timepoints) + " volumes × " + fmt(trSeconds) +
                                " s = " + fmt(runSeconds) + " s)";

    Design d;
    d.timepoints = timepoints;

    // Group by trial type, sorted by name; an empty type is the one regressor "task".
    std::map<std::string, std::vector<size_t>> byType;
    for (size_t i = 0; i < events.size(); ++i) {
        const Event& e = events[i];
        checkEvent(e, i, eventsPath);
        const std::string where =
            e.line > 0 ? "line " + std::to_string(e.line) : "event #" + std::to_string(i + 1);
        if (e.onset >= runSeconds)
            throw FormatError(eventsPath, where + ", column onset", fmt(e.onset), "past the end of the run " + runText);
        if (e.onset + e.duration > runSeconds)
            d.warnings.push_back(eventsPath + ": " + where + ": the event from " + fmt(e.onset) + " s lasting " +
                                 fmt(e.duration) + " s extends past the end of the run " + runText +
                                 "; clipped to " + fmt(runSeconds - e.onset) + " s");
        byType[e.trialType.empty() ? std::string("task") : e.trialType].push_back(i);
    }

    // Micro-time grid: 16 bins per TR; bin j covers [j·dt, (j+1)·dt). Volume t
    // is taken as acquired at t·TR (the reference slice time after slice-timing
    // correction), so its sample is the convolution at bin 16·t.
    const size_t micro = 16;
    const double dt = trSeconds / static_cast<double>(micro);
    const size_t bins = timepoints * micro;
    const std::vector<double> hrf = canonicalHrf(dt);

    std::vector<double> box(bins);
    for (const auto& [name, members] : byType) {
        std::fill(box.begin(), box.end(), 0.0);
        for (size_t i : members) {
            const Event& e = events[i];
            const double end = std::min(e.onset + e.duration, runSeconds);
            const size_t first = static_cast<size_t>(std::floor(e.onset / dt));
            if (e.duration == 0.0) {
                // BIDS impulse events: a stick of one micro-time bin.
                if (first < bins) box[first] = std::min(1.0, box[first] + 1.0);
                continue;
            }
            // Each bin gets the fraction of it the event covers (1 inside the
            // event, partial at fractional edges); overlapping events saturate at 1.
            for (size_t j = first; j < bins; ++j) {
                const double b0 = static_cast<double>(j) * dt, b1 = b0 + dt;
                if (b0 >= end) break;
                const double cover = (std::min(b1, end) - std::max(b0, e.onset)) / dt;
                if (cover > 0.0) box[j] = std::min(1.0, box[j] + cover);
            }
        }
        std::vector<double> col(timepoints);
        for (size_t t = 0; t < timepoints; ++t) {
            const size_t j = t * micro;
            const size_t lags = std::min(j + 1, hrf.size());
            double s = 0.0;
            for (size_t k = 0; k < lags; ++k) s += hrf[k] * box[j - k];
            col[t] = s;
        }
        d.taskNames.push_back(name);
        d.X.push_back(std::move(col));
    }
    d.taskCount = d.X.size();
    for (auto& c : legendreDrift(timepoints, driftOrder)) d.X.push_back(std::move(c));

    d.inTask.assign(timepoints, false);
    for (size_t t = 0; t < timepoints; ++t) {
        const double time = static_cast<double>(t) * trSeconds;
        for (const Event& e : events)
            if (time >= e.onset && time < e.onset + e.duration) {
                d.inTask[t] = true;
                break;
            }
    }
    return d;
}

OlsFit::OlsFit(const Design& d) : n_(d.timepoints), cols_(d.X.size()), tasks_(d.taskCount) {
    const std::string what = "design";
    if (cols_ == 0) throw FormatError(what, "columns", "0", "the design has no regressors");
    if (tasks_ > cols_)
        throw FormatError(what, "taskCount", std::to_string(tasks_),
                          "more task regressors than columns (" + std::to_string(cols_) + ")");
    for (size_t c = 0; c < cols_; ++c) {
        if (d.X[c].size() != n_)
            throw FormatError(what, columnName(d, c), std::to_string(d.X[c].size()) + " values",
                              "the design has " + std::to_string(n_) + " timepoints");
        for (double v : d.X[c])
            if (!std::isfinite(v)) throw FormatError(what, columnName(d, c), fmt(v), "the regressor is not finite");
    }
    if (n_ <= cols_)
        throw FormatError(what, "timepoints", std::to_string(n_),
                          "need more volumes than the " + std::to_string(cols_) +
                              " regressors to estimate the residual variance");

    const size_t p = cols_;
    // Gram matrix G = XᵀX, then its correlation form C = S⁻¹GS⁻¹ (S = column
    // norms) so the singularity test does not depend on the regressors' scales.
    gram_.assign(p * p, 0.0);
    for (size_t a = 0; a < p; ++a)
        for (size_t b = 0; b <= a; ++b) {
            double s = 0.0;
            for (size_t t = 0; t < n_; ++t) s += d.X[a][t] * d.X[b][t];
            gram_[a * p + b] = gram_[b * p + a] = s;
        }
    std::vector<double> norm(p);
    for (size_t c = 0; c < p; ++c) {
        norm[c] = std::sqrt(gram_[c * p + c]);
        if (!(norm[c] > 0.0))
            throw FormatError(what, columnName(d, c), "all zeros",
                              "the regressor is zero at every volume (are its events inside the run?)");
    }
    std::vector<double> L(p * p, 0.0);  // Cholesky factor of C, lower triangular
    // Column k's pivot² is 1 - R² of regressing column k on the earlier ones;
    // below this the fit would amplify rounding by more than ~1e5.
    const double tolerance = 1e-10;
    for (size_t k = 0; k < p; ++k) {
        for (size_t j = 0; j <= k; ++j) {
            double s = gram_[k * p + j] / (norm[k] * norm[j]);
            for (size_t m = 0; m < j; ++m) s -= L[k * p + m] * L[j * p + m];
            if (j < k) {
                L[k * p + j] = s / L[j * p + j];
            } else if (s < tolerance) {
                // Which earlier regressors column k is (nearly) a combination of:
                // solve Lₖ₋ᵀ b = l for the normalised coefficients b.
                std::vector<double> b(k);
                for (size_t jj = k; jj-- > 0;) {
                    double v = L[k * p + jj];
                    for (size_t m = jj + 1; m < k; ++m) v -= L[m * p + jj] * b[m];
                    b[jj] = v / L[jj * p + jj];
                }
                std::string others;
                for (size_t jj = 0; jj < k; ++jj)
                    if (std::fabs(b[jj]) > 1e-6) others += (others.empty() ? "" : ", ") + columnName(d, jj);
                throw FormatError(what, "regressor " + columnName(d, k), "",
                                  "the design is rank deficient: this regressor is (nearly) a linear combination of " +
                                      (others.empty() ? std::string("the earlier regressors") : others) +
                                      " (1 - R² = " + fmt(std::max(s, 0.0)) +
                                      "); remove or merge the duplicate trial types or lower the drift order");
            } else {
                L[k * p + k] = std::sqrt(s);
            }
        }
    }
    // C⁻¹ = L⁻ᵀL⁻¹, then (XᵀX)⁻¹ = S⁻¹C⁻¹S⁻¹.
    std::vector<double> inv = inverseFromCholesky(L, p);
    for (size_t a = 0; a < p; ++a)
        for (size_t b = 0; b < p; ++b) inv[a * p + b] /= norm[a] * norm[b];
    xtxInvDiag_.resize(p);
    for (size_t k = 0; k < p; ++k) xtxInvDiag_[k] = inv[k * p + k];

    pinv_.assign(p * n_, 0.0);
    for (size_t k = 0; k < p; ++k)
        for (size_t c = 0; c < p; ++c) {
            const double w = inv[k * p + c];
            double* row = &pinv_[k * n_];
            for (size_t t = 0; t < n_; ++t) row[t] += w * d.X[c][t];
        }

    // The betas of a constant series; when the constant is in the column
    // space, fit() centres y first so that |y|² - βᵀGβ does not cancel.
    constCoef_.assign(p, 0.0);
    for (size_t k = 0; k < p; ++k)
        for (size_t t = 0; t < n_; ++t) constCoef_[k] += pinv_[k * n_ + t];
    double miss = 0.0;
    for (size_t t = 0; t < n_; ++t) {
        double fitted = 0.0;
        for (size_t c = 0; c < p; ++c) fitted += d.X[c][t] * constCoef_[c];
        miss += (1.0 - fitted) * (1.0 - fitted);
    }
    hasConstant_ = miss < 1e-12 * static_cast<double>(n_);
    if (hasConstant_) {
        // Exact zeros where a column plays no part in the constant (rounding
        // would otherwise give a constant voxel a task beta of ~1e-14 and an
        // infinite t).
        for (size_t k = 0; k < p; ++k)
            if (std::fabs(constCoef_[k]) * norm[k] < 1e-9 * std::sqrt(static_cast<double>(n_))) constCoef_[k] = 0.0;
    } else {
        std::fill(constCoef_.begin(), constCoef_.end(), 0.0);
    }
}

void OlsFit::fit(const float* series, Result& out) const {
    const size_t p = cols_, n = n_;
    out.beta.resize(p);  // no allocation once the Result has been used
    out.t.resize(tasks_);

    // When the constant is in the column space, fit y_c = y - mean: then
    // β = β_c + mean·pinv·1, and RSS = |y_c|² - β_cᵀ(XᵀX)β_c (exact at the
    // least-squares solution) is a difference of numbers of the size of the
    // signal's variance, not of its mean².
    double mean = 0.0;
    if (hasConstant_) mean = sumCentred(series, 0.0, n, false) / static_cast<double>(n);
    const double yy = sumCentred(series, mean, n, true);
    // β_c = pinv·y_c: the dense p × n matvec. out.beta holds β_c until the end.
    for (size_t k = 0; k < p; k += 4)
        matvecCentred(&pinv_[k * n], std::min<size_t>(4, p - k), series, mean, n, &out.beta[k]);
    out.sigma2 = residualVariance(out.beta.data(), gram_.data(), p, yy, n - p);
    for (size_t k = 0; k < p; ++k) out.beta[k] += mean * constCoef_[k];

    taskTValues(out.beta.data(), out.sigma2, xtxInvDiag_.data(), tasks_, out.t.data());
}

}  // namespace boldcast
