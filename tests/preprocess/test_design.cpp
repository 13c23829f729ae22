// Tests for the task design: the BIDS events reader and its messages, SPM's
// canonical HRF, the design matrix (closed forms) and the per-voxel OLS fit.
#include "boldcast/design.h"
#include "boldcast/error.h"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <limits>
#include <numeric>
#include <random>
#include <string>
#include <vector>

#include "test_paths.h"

using boldcast::Design;
using boldcast::Event;
using boldcast::FormatError;
using boldcast::IoError;
using boldcast::OlsFit;
using Catch::Contains;

namespace {

std::string writeEvents(const std::string& name, const std::string& content) {
    static const std::string dir = boldcast::test::scratchDir("design-events");
    const std::string path = dir + "/" + name;
    std::ofstream out(path, std::ios::binary);
    out << content;
    return path;
}

Event event(double onset, double duration, const std::string& type = "", size_t line = 0) {
    Event e;
    e.onset = onset;
    e.duration = duration;
    e.trialType = type;
    e.line = line;
    return e;
}

// Blocks of `on` seconds every `period` seconds from `start`, within `run` seconds.
std::vector<Event> blocks(double start, double on, double period, double run, const std::string& type = "") {
    std::vector<Event> ev;
    for (double t = start; t + on <= run; t += period) ev.push_back(event(t, on, type, ev.size() + 2));
    return ev;
}

double dot(const std::vector<double>& a, const std::vector<double>& b) {
    double s = 0.0;
    for (size_t i = 0; i < a.size(); ++i) s += a[i] * b[i];
    return s;
}

// Deterministic standard normal draws (Box-Muller on a seeded mt19937_64), the
// same on every standard library.
struct Gauss {
    std::mt19937_64 rng;
    explicit Gauss(uint64_t seed) : rng(seed) {}
    double uniform() { return (static_cast<double>(rng() >> 11) + 0.5) * (1.0 / 9007199254740992.0); }
    double operator()() {
        const double u1 = uniform(), u2 = uniform();
        return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
    }
};

double mean(const std::vector<double>& v) { return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size()); }

double stddev(const std::vector<double>& v) {
    const double m = mean(v);
    double s = 0.0;
    for (double x : v) s += (x - m) * (x - m);
    return std::sqrt(s / static_cast<double>(v.size() - 1));
}

}  // namespace

// ---- HRF -------------------------------------------------------------------

TEST_CASE("canonicalHrf follows spm_hrf: peak near 5 s, undershoot near 15-16 s, unit sum", "[design]") {
    const double dt = 0.1;
    const std::vector<double> h = boldcast::canonicalHrf(dt);
    REQUIRE(h.size() == 321);  // 0 .. 32 s inclusive
    CHECK(std::accumulate(h.begin(), h.end(), 0.0) == Approx(1.0).margin(1e-12));
    CHECK(h[0] == 0.0);
    const double peak = static_cast<double>(std::max_element(h.begin(), h.end()) - h.begin()) * dt;
    const double trough = static_cast<double>(std::min_element(h.begin(), h.end()) - h.begin()) * dt;
    CHECK(peak >= 4.5);
    CHECK(peak <= 5.5);
    CHECK(trough >= 15.0);
    CHECK(trough <= 16.0);
    CHECK(*std::min_element(h.begin(), h.end()) < 0.0);
    // Closed form at t = 5 s relative to t = 10 s: g6(t) - g16(t)/6 (unit-sum scale cancels).
    auto raw = [](double t) {
        return std::pow(t, 5) * std::exp(-t) / 120.0 - std::pow(t, 15) * std::exp(-t) / (1307674368000.0 * 6.0);
    };
    CHECK(h[50] / h[100] == Approx(raw(5.0) / raw(10.0)).epsilon(1e-12));

    const std::vector<double> hcp = boldcast::canonicalHrf(0.72 / 16);
    CHECK(std::accumulate(hcp.begin(), hcp.end(), 0.0) == Approx(1.0).margin(1e-12));
    CHECK(hcp.size() == static_cast<size_t>(std::ceil(32.0 / (0.72 / 16))) + 1);

    CHECK_THROWS_AS(boldcast::canonicalHrf(0.0), FormatError);
    CHECK_THROWS_AS(boldcast::canonicalHrf(-1.0), FormatError);
    CHECK_THROWS_AS(boldcast::canonicalHrf(std::numeric_limits<double>::quiet_NaN()), FormatError);
}

// ---- events.tsv ------------------------------------------------------------

TEST_CASE("readEventsTsv parses a BIDS table with a BOM, CRLF, blank lines and extra columns", "[design]") {
    const std::string path = writeEvents("bom_crlf.tsv",
                                         "\xEF\xBB\xBFonset\tduration\ttrial_type\tresponse_time\r\n"
                                         "0\t10\tfaces\t0.5\r\n"
                                         "\r\n"
                                         "20.5\t10.25\thouses\tn/a\r\n"
                                         "4e1\t0\tfaces\t1\r\n");
    const std::vector<Event> ev = boldcast::readEventsTsv(path);
    REQUIRE(ev.size() == 3);
    CHECK(ev[0].onset == 0.0);
    CHECK(ev[0].duration == 10.0);
    CHECK(ev[0].trialType == "faces");
    CHECK(ev[0].line == 2);
    CHECK(ev[1].onset == 20.5);
    CHECK(ev[1].duration == 10.25);
    CHECK(ev[1].trialType == "houses");
    CHECK(ev[1].line == 4);
    CHECK(ev[2].onset == 40.0);
    CHECK(ev[2].duration == 0.0);
    CHECK(ev[2].line == 5);
}

TEST_CASE("readEventsTsv takes the columns in any order, trial_type optional, no final newline", "[design]") {
    SECTION("reordered") {
        const auto ev = boldcast::readEventsTsv(writeEvents("reordered.tsv", "trial_type\tduration\tonset\nb\t2\t1\na\t3\t7"));
        REQUIRE(ev.size() == 2);
        CHECK(ev[0].onset == 1.0);
        CHECK(ev[0].duration == 2.0);
        CHECK(ev[0].trialType == "b");
        CHECK(ev[1].onset == 7.0);
        CHECK(ev[1].trialType == "a");
    }
    SECTION("no trial_type") {
        const auto ev = boldcast::readEventsTsv(writeEvents("notype.tsv", "onset\tduration\n\n1.5\t2\n"));
        REQUIRE(ev.size() == 1);
        CHECK(ev[0].trialType.empty());
        CHECK(ev[0].line == 3);
    }
    SECTION("header only") {
        CHECK(boldcast::readEventsTsv(writeEvents("header_only.tsv", "onset\tduration\n")).empty());
    }
}

TEST_CASE("readEventsTsv errors name the file, line, column and value", "[design]") {
    SECTION("missing file") {
        const std::string path = boldcast::test::scratchDir("design-missing") + "/nope.tsv";
        CHECK_THROWS_AS(boldcast::readEventsTsv(path), IoError);
        CHECK_THROWS_WITH(boldcast::readEventsTsv(path), Contains("nope.tsv"));
    }
    SECTION("empty file") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("empty.tsv", "")), Contains("empty"));
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("blank.tsv", "\xEF\xBB\xBF\r\n\n")), Contains("empty"));
    }
    SECTION("missing onset") {
        const std::string path = writeEvents("no_onset.tsv", "start\tduration\n1\t2\n");
        CHECK_THROWS_AS(boldcast::readEventsTsv(path), FormatError);
        CHECK_THROWS_WITH(boldcast::readEventsTsv(path), Contains("no_onset.tsv") && Contains("line 1, column onset"));
    }
    SECTION("missing duration, after blank lines") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("no_duration.tsv", "\n\nonset\tlength\n1\t2\n")),
                          Contains("line 3, column duration"));
    }
    SECTION("comma separated: a hint") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("csv.tsv", "onset,duration\n1,2\n")),
                          Contains("line 1, column onset") && Contains("tab separated"));
    }
    SECTION("duplicate column") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("dup.tsv", "onset\tduration\tonset\n1\t2\t3\n")),
                          Contains("line 1, column onset") && Contains("twice"));
    }
    SECTION("ragged rows") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("short.tsv", "onset\tduration\n0\t1\n5\n")),
                          Contains("line 3") && Contains("1 fields") && Contains("2 tab-separated columns"));
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("long.tsv", "onset\tduration\r\n0\t1\t\r\n")),
                          Contains("line 2") && Contains("3 fields"));
    }
    SECTION("non-numeric onset") {
        CHECK_THROWS_WITH(
            boldcast::readEventsTsv(writeEvents("abc.tsv", "onset\tduration\n0\t1\n\nabc\t2\n")),
            Contains("abc.tsv: line 4, column onset = abc") && Contains("not a number"));
    }
    SECTION("trailing garbage is not a number") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("units.tsv", "onset\tduration\n1.5s\t2\n")),
                          Contains("line 2, column onset = 1.5s"));
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("twonum.tsv", "onset\tduration\n1\t2 3\n")),
                          Contains("line 2, column duration = 2 3"));
    }
    SECTION("empty field") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("blankfield.tsv", "onset\tduration\n\t2\n")),
                          Contains("line 2, column onset") && Contains("empty"));
    }
    SECTION("non-finite") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("inf.tsv", "duration\tonset\n1\tinf\n")),
                          Contains("line 2, column onset = inf") && Contains("finite"));
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("nan.tsv", "onset\tduration\n1\t2\n3\tnan\n")),
                          Contains("line 3, column duration = nan") && Contains("finite"));
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("huge.tsv", "onset\tduration\n1e999\t2\n")),
                          Contains("line 2, column onset = 1e999"));
    }
    SECTION("n/a") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("na.tsv", "onset\tduration\ttrial_type\n1\tn/a\tx\n")),
                          Contains("line 2, column duration = n/a"));
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("na_onset.tsv", "onset\tduration\nn/a\t1\n")),
                          Contains("line 2, column onset = n/a"));
    }
    SECTION("negative") {
        CHECK_THROWS_WITH(boldcast::readEventsTsv(writeEvents("neg_onset.tsv", "onset\tduration\r\n-1\t2\r\n")),
                          Contains("line 2, column onset = -1") && Contains("negative"));
        CHECK_THROWS_WITH(
            boldcast::readEventsTsv(writeEvents("neg_duration.tsv", "onset\tduration\n1\t2\n\n\n4\t-0.5\n")),
            Contains("line 5, column duration = -0.5") && Contains("negative"));
    }
}

// ---- design ----------------------------------------------------------------

TEST_CASE("buildDesign: one regressor per trial type, in name order, then orthonormal drift", "[design]") {
    std::vector<Event> ev = {event(30, 10, "houses", 2), event(0, 10, "faces", 3), event(60, 10, "houses", 4)};
    const Design d = boldcast::buildDesign(ev, 50, 2.0, 3, "ev.tsv");
    REQUIRE(d.taskCount == 2);
    REQUIRE(d.taskNames == std::vector<std::string>{"faces", "houses"});
    REQUIRE(d.timepoints == 50);
    REQUIRE(d.X.size() == 2 + 4);
    for (const auto& c : d.X) REQUIRE(c.size() == 50);
    CHECK(d.warnings.empty());
    // faces (onset 0) responds before houses (onset 30).
    CHECK(d.X[0][3] > 0.1);
    CHECK(d.X[1][3] == 0.0);
    // Drift: orthonormal, column 0 the constant.
    for (size_t a = 2; a < 6; ++a)
        for (size_t b = 2; b < 6; ++b) CHECK(dot(d.X[a], d.X[b]) == Approx(a == b ? 1.0 : 0.0).margin(1e-12));
    for (double v : d.X[2]) CHECK(v == Approx(1.0 / std::sqrt(50.0)).epsilon(1e-12));
    CHECK(d.X[3].front() < 0.0);
    CHECK(d.X[3].back() > 0.0);
    // inTask: t·TR inside [onset, onset + duration).
    for (size_t t = 0; t < 50; ++t) {
        const double s = 2.0 * static_cast<double>(t);
        const bool inside = (s < 10) || (s >= 30 && s < 40) || (s >= 60 && s < 70);
        CHECK(d.inTask[t] == inside);
    }
}

TEST_CASE("buildDesign regressors match the closed forms", "[design]") {
    const double tr = 2.0;
    const size_t n = 40;
    const std::vector<double> h = boldcast::canonicalHrf(tr / 16);
    SECTION("a block covering the run is the cumulative HRF, reaching 1") {
        const Design d = boldcast::buildDesign({event(0, 80)}, n, tr, 0, "ev.tsv");
        REQUIRE(d.taskNames == std::vector<std::string>{"task"});
        for (size_t t = 0; t < n; ++t) {
            double cum = 0.0;
            for (size_t k = 0; k <= std::min(16 * t, h.size() - 1); ++k) cum += h[k];
            CHECK(d.X[0][t] == Approx(cum).margin(1e-12));
        }
        CHECK(d.X[0][n - 1] == Approx(1.0).margin(1e-12));
        CHECK(std::all_of(d.inTask.begin(), d.inTask.end(), [](bool b) { return b; }));
    }
    SECTION("a zero-duration event is the HRF from its onset") {
        const Design d = boldcast::buildDesign({event(4.0, 0.0, "stick")}, n, tr, 1, "ev.tsv");
        for (size_t t = 0; t < n; ++t) {
            const double expected = (16 * t >= 32 && 16 * t - 32 < h.size()) ? h[16 * t - 32] : 0.0;
            CHECK(d.X[0][t] == Approx(expected).margin(1e-15));
        }
    }
    SECTION("a block on a micro-time edge: sum of the HRF over the lags it covers") {
        // onset 3 s = bin 24, duration 5 s = 40 bins.
        const Design d = boldcast::buildDesign({event(3.0, 5.0)}, n, tr, 0, "ev.tsv");
        for (size_t t = 0; t < n; ++t) {
            double expected = 0.0;
            for (size_t j = 24; j < 64; ++j)
                if (16 * t >= j && 16 * t - j < h.size()) expected += h[16 * t - j];
            CHECK(d.X[0][t] == Approx(expected).margin(1e-12));
        }
    }
}

TEST_CASE("buildDesign rejects events past the run and warns about clipped ones", "[design]") {
    SECTION("onset at or past the end") {
        const std::vector<Event> ev = {event(0, 10, "", 2), event(80, 4, "", 3)};
        CHECK_THROWS_AS(boldcast::buildDesign(ev, 40, 2.0, 1, "sub-01_events.tsv"), FormatError);
        CHECK_THROWS_WITH(boldcast::buildDesign(ev, 40, 2.0, 1, "sub-01_events.tsv"),
                          Contains("sub-01_events.tsv: line 3, column onset = 80") &&
                              Contains("past the end of the run (40 volumes × 2 s = 80 s)"));
    }
    SECTION("extending past the end is clipped, with a warning") {
        const Design d = boldcast::buildDesign({event(0, 10, "", 2), event(70, 20, "", 3)}, 40, 2.0, 1, "e.tsv");
        REQUIRE(d.warnings.size() == 1);
        CHECK_THAT(d.warnings[0], Contains("e.tsv") && Contains("line 3") && Contains("clipped to 10 s"));
        CHECK(d.inTask[39]);
    }
    SECTION("no events") {
        CHECK_THROWS_WITH(boldcast::buildDesign({}, 40, 2.0, 1, "none.tsv"), Contains("none.tsv") && Contains("no events"));
    }
    SECTION("bad arguments") {
        CHECK_THROWS_AS(boldcast::buildDesign({event(0, 1)}, 40, 0.0, 1, "e.tsv"), FormatError);
        CHECK_THROWS_AS(boldcast::buildDesign({event(0, 1)}, 40, 2.0, -1, "e.tsv"), FormatError);
        CHECK_THROWS_AS(boldcast::buildDesign({event(0, 1)}, 0, 2.0, 0, "e.tsv"), FormatError);
        CHECK_THROWS_WITH(boldcast::buildDesign({event(-1, 1, "", 5)}, 40, 2.0, 0, "e.tsv"),
                          Contains("line 5, column onset"));
    }
}

// ---- OLS -------------------------------------------------------------------

TEST_CASE("OlsFit recovers exact betas of a noise-free series", "[design]") {
    const size_t n = 120;
    const Design d = boldcast::buildDesign(blocks(10, 20, 40, 240), n, 2.0, 2, "ev.tsv");
    REQUIRE(d.X.size() == 4);
    std::vector<float> y(n);
    for (size_t t = 0; t < n; ++t) y[t] = static_cast<float>(3.0 * d.X[0][t] + 2.0 * d.X[1][t] + 0.5 * d.X[2][t]);
    const OlsFit fit(d);
    REQUIRE(fit.columns() == 4);
    OlsFit::Result r;
    fit.fit(y.data(), r);
    REQUIRE(r.beta.size() == 4);
    REQUIRE(r.t.size() == 1);
    CHECK(r.beta[0] == Approx(3.0).margin(1e-6));
    CHECK(r.beta[1] == Approx(2.0).margin(1e-6));
    CHECK(r.beta[2] == Approx(0.5).margin(1e-6));
    CHECK(r.beta[3] == Approx(0.0).margin(1e-6));
    CHECK(r.sigma2 < 1e-12);
    CHECK(r.t[0] > 1e3);

    // Reusing the Result neither reallocates nor keeps stale values.
    const double* betaStorage = r.beta.data();
    for (size_t t = 0; t < n; ++t) y[t] = static_cast<float>(-1.0 * d.X[0][t] + 1000.0 * d.X[1][t]);
    fit.fit(y.data(), r);
    CHECK(r.beta.data() == betaStorage);
    CHECK(r.beta[0] == Approx(-1.0).margin(1e-4));
    CHECK(r.beta[1] == Approx(1000.0).epsilon(1e-7));
    CHECK(r.t[0] < -1e3);
}

TEST_CASE("OlsFit t statistics follow theory under Gaussian noise", "[design]") {
    const size_t n = 400, draws = 500;
    const double tr = 2.0;
    const Design d = boldcast::buildDesign(blocks(10, 20, 40, 800), n, tr, 2, "ev.tsv");
    const OlsFit fit(d);

    // SE of the task beta at σ = 1: 1 / |task column with the (orthonormal) drift projected out|.
    std::vector<double> xr = d.X[0];
    for (size_t c = 1; c < d.X.size(); ++c) {
        const double a = dot(xr, d.X[c]);
        for (size_t t = 0; t < n; ++t) xr[t] -= a * d.X[c][t];
    }
    const double se = 1.0 / std::sqrt(dot(xr, xr));

    auto run = [&](double beta, uint64_t seed, std::vector<double>& ts, std::vector<double>& betas,
                   std::vector<double>& sigmas) {
        Gauss g(seed);
        std::vector<float> y(n);
        OlsFit::Result r;
        for (size_t k = 0; k < draws; ++k) {
            for (size_t t = 0; t < n; ++t)
                y[t] = static_cast<float>(1000.0 + 5.0 * d.X[3][t] + beta * d.X[0][t] + g());
            fit.fit(y.data(), r);
            ts.push_back(r.t[0]);
            betas.push_back(r.beta[0]);
            sigmas.push_back(r.sigma2);
        }
    };
    SECTION("beta 0.5: mean t within 10% of beta / SE") {
        std::vector<double> ts, betas, sigmas;
        run(0.5, 20240601, ts, betas, sigmas);
        const double expected = 0.5 / se;
        REQUIRE(expected > 2.0);  // the test must have power to tell 10%
        CHECK(mean(ts) == Approx(expected).epsilon(0.10));
        CHECK(mean(betas) == Approx(0.5).margin(3.0 * se / std::sqrt(double(draws)) + 1e-3));
        CHECK(stddev(betas) == Approx(se).epsilon(0.10));
        CHECK(mean(sigmas) == Approx(1.0).epsilon(0.02));
    }
    SECTION("beta 0: the null t has mean 0 and std 1") {
        std::vector<double> ts, betas, sigmas;
        run(0.0, 7, ts, betas, sigmas);
        CHECK(std::fabs(mean(ts)) < 0.15);
        CHECK(stddev(ts) == Approx(1.0).epsilon(0.10));
    }
}

TEST_CASE("OlsFit rejects rank-deficient designs, naming the regressors", "[design]") {
    SECTION("two trial types with identical events") {
        const std::vector<Event> ev = {event(10, 10, "left"), event(50, 10, "left"), event(10, 10, "right"),
                                       event(50, 10, "right")};
        const Design d = boldcast::buildDesign(ev, 60, 2.0, 1, "ev.tsv");
        CHECK_THROWS_AS(OlsFit(d), FormatError);
        CHECK_THROWS_WITH(OlsFit(d), Contains("rank deficient") && Contains("'right'") && Contains("'left'"));
    }
    SECTION("a zero regressor") {
        Design d = boldcast::buildDesign({event(10, 10)}, 60, 2.0, 1, "ev.tsv");
        std::fill(d.X[0].begin(), d.X[0].end(), 0.0);
        CHECK_THROWS_WITH(OlsFit(d), Contains("'task'") && Contains("zero"));
    }
    SECTION("a task regressor that is a drift term") {
        Design d = boldcast::buildDesign({event(10, 10)}, 60, 2.0, 2, "ev.tsv");
        for (size_t t = 0; t < 60; ++t) d.X[0][t] = 2.0 * d.X[2][t] - d.X[1][t];
        CHECK_THROWS_WITH(OlsFit(d), Contains("drift order 1") && Contains("'task'") && Contains("drift order 0"));
    }
    SECTION("no degrees of freedom") {
        const Design d = boldcast::buildDesign({event(0, 2)}, 3, 2.0, 2, "ev.tsv");
        CHECK_THROWS_WITH(OlsFit(d), Contains("more volumes"));
    }
}

TEST_CASE("OlsFit edge cases: constant and NaN series", "[design]") {
    const size_t n = 60;
    const Design d = boldcast::buildDesign(blocks(10, 10, 30, 120), n, 2.0, 1, "ev.tsv");
    const OlsFit fit(d);
    OlsFit::Result r;
    std::vector<float> y(n, 500.0f);
    fit.fit(y.data(), r);
    CHECK(r.beta[0] == Approx(0.0).margin(1e-9));
    CHECK(r.beta[1] == Approx(500.0 * std::sqrt(double(n))).epsilon(1e-9));
    CHECK(r.sigma2 < 1e-12);
    CHECK(std::isfinite(r.t[0]));
    y[7] = std::numeric_limits<float>::quiet_NaN();
    fit.fit(y.data(), r);
    CHECK(std::isnan(r.beta[0]));
    CHECK(std::isnan(r.sigma2));
    CHECK(std::isnan(r.t[0]));
}
