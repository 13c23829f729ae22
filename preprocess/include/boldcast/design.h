// Task designs: BIDS events tables, the canonical HRF, and per-voxel OLS.
#pragma once

#include <string>
#include <vector>

namespace boldcast {

struct Event {
    double onset = 0.0;     // seconds from the first kept volume's acquisition
    double duration = 0.0;  // seconds
    std::string trialType;  // "" when the table has no trial_type column
    size_t line = 0;        // 1-based line in the file, for messages
};

// A BIDS table's lines (events, confounds), numbered from 1 by their index + 1: a UTF-8
// byte order mark dropped, one '\r' before each '\n' (CRLF) dropped. `what` names the
// table in the IoError when it cannot be read ("the events table").
std::vector<std::string> readTableLines(const std::string& path, const std::string& what);

// Reads a BIDS events.tsv: a header row naming at least onset and duration
// (trial_type optional; other columns ignored), tab separated. Errors are
// boldcast::FormatError naming the file, the line number, the column and the
// value: non-numeric or non-finite onset, negative duration, missing columns,
// ragged rows. "n/a" durations are errors too.
std::vector<Event> readEventsTsv(const std::string& path);

// SPM's canonical double-gamma HRF sampled at dt seconds over 32 s: peak
// gamma(6, 1) minus gamma(16, 1)/6, normalised to unit sum.
std::vector<double> canonicalHrf(double dt);

// The design: one regressor per distinct trial type (boxcar of its events at
// 1/16 TR resolution, convolved with the HRF, sampled at each volume's
// mid-acquisition time t·TR), plus Legendre drift terms of the given order.
struct Design {
    std::vector<std::string> taskNames;
    size_t timepoints = 0;
    size_t taskCount = 0;                 // the first taskCount columns are the task regressors
    std::vector<std::vector<double>> X;   // columns: X[c][t]
    std::vector<bool> inTask;             // per volume: inside any event (+ HRF delay of 0 s: the raw blocks)
    // Problems that did not stop the build but that a user should see, e.g.
    // "events.tsv line 9: ... extends past the end of the run ...; clipped".
    std::vector<std::string> warnings;
};
// Throws FormatError naming the events file and line when an event lies past the end of the run.
Design buildDesign(const std::vector<Event>& events, size_t timepoints, double trSeconds, int driftOrder,
                   const std::string& eventsPath);

// Ordinary least squares for many voxels against one design, via a
// precomputed pseudo-inverse. For each series: betas, residual variance, and
// the t statistic of each task regressor.
class OlsFit {
public:
    explicit OlsFit(const Design& d);  // throws when the design is rank deficient
    struct Result {
        std::vector<double> beta;   // one per column
        double sigma2 = 0.0;        // residual variance (dof = n - columns)
        std::vector<double> t;      // one per task regressor
    };
    void fit(const float* series, Result& out) const;
    size_t columns() const { return cols_; }

private:
    size_t n_, cols_, tasks_;
    std::vector<double> pinv_;  // cols x n
    std::vector<double> xtxInvDiag_;
    std::vector<double> gram_;       // XᵀX, cols x cols (for RSS = |y|² - βᵀXᵀXβ)
    std::vector<double> constCoef_;  // pinv·1: the betas of a constant series
    bool hasConstant_ = false;       // the constant lies in the column space (centre y before the RSS)
};

}  // namespace boldcast
