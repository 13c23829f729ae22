// Where tests find their inputs and may write scratch files.
#pragma once

#include <string>

namespace boldcast::test {

// CTest reports a test that exits with this code as skipped (SKIP_RETURN_CODE).
constexpr int kSkipReturnCode = 77;

std::string sourceDir();   // the repository root
std::string mricronDir();  // /usr/share/mricron (Debian's mricron-data)

// The outside fixtures (real NIfTI files written by other tools): the folder named by
// the environment variable BOLDCAST_FIXTURES, by default ../shared/data beside the
// repository. The tree builds and passes without them; tests that need them skip.
std::string fixturesDir();

// FIXTURES/relative, when it exists. When it does not, the test is skipped: the reason
// (the path and how to provide it) goes to stdout and the process exits with
// kSkipReturnCode, which CTest reports as "Skipped" (each test case runs in a process
// of its own under CTest).
std::string requireFixture(const std::string& relative);

// Skips the test (as requireFixture does) when there is no display to open a GL
// context on: no DISPLAY or WAYLAND_DISPLAY (CTest runs GL tests under xvfb-run when
// it is installed, which sets DISPLAY).
void requireDisplay();

// A fresh, empty scratch directory for one test (under $TMPDIR/boldcast-tests/<pid>/).
std::string scratchDir(const std::string& name);

}  // namespace boldcast::test
