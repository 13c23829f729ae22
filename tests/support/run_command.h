// Running one of our executables as a user would, for the CLI tests.
#pragma once

#include <string>
#include <vector>

namespace boldcast::test {

struct CommandResult {
    int code = -1;  // exit status (-1: killed by a signal)
    std::string out, err;
};

// Runs `exe` with shell-quoted arguments, after `environment` (VAR=value ...);
// stdout is captured, stderr through scratch/stderr.txt.
CommandResult runCommand(const std::string& exe, const std::vector<std::string>& args, const std::string& scratch,
                         const std::string& environment = "");

}  // namespace boldcast::test
