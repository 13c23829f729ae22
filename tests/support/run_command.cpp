#include "run_command.h"

#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <fstream>
#include <iterator>

namespace boldcast::test {

CommandResult runCommand(const std::string& exe, const std::vector<std::string>& args, const std::string& scratch,
                         const std::string& environment) {
    std::string cmd = environment.empty() ? exe : environment + " " + exe;
    for (const auto& a : args) cmd += " '" + a + "'";
    const std::string errFile = scratch + "/stderr.txt";
    cmd += " 2>'" + errFile + "'";
    CommandResult r;
    FILE* p = popen(cmd.c_str(), "r");
    REQUIRE(p != nullptr);
    char buf[4096];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
    const int status = pclose(p);
    r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    std::ifstream e(errFile);
    r.err.assign(std::istreambuf_iterator<char>(e), {});
    return r;
}

}  // namespace boldcast::test
