// Where tests find their inputs and may write scratch files.
#pragma once

#include <string>

namespace boldcast::test {

std::string sourceDir();   // the repository root
std::string sharedDir();   // ../shared beside the repository
std::string mricronDir();  // /usr/share/mricron (Debian's mricron-data)
// A fresh, empty scratch directory for one test (under $TMPDIR/boldcast-tests/<pid>/).
std::string scratchDir(const std::string& name);

}  // namespace boldcast::test
