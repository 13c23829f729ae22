// A main() for fuzz targets built without libFuzzer: runs
// LLVMFuzzerTestOneInput once over every file named on the command line, and
// over every regular file under each directory named (recursively, in sorted
// order). Used by CTest (fuzz/nifti_corpus_replay) to replay the regression
// corpus, and by hand to reproduce a crash with any compiler:
//
//   fuzz_nifti_replay fuzz/corpus/nifti            # the whole corpus
//   fuzz_nifti_replay crash-1234abcd              # one input
//
// Exits 0 when every input ran (a crash ends the process, as under libFuzzer),
// 2 on a usage error or an unreadable path. Prints the slowest inputs.
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace fs = std::filesystem;

static bool readFile(const fs::path& p, std::vector<uint8_t>& out) {
    std::ifstream in(p, std::ios::binary);
    if (!in) return false;
    out.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    return !in.bad();
}

int main(int argc, char** argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s FILE_OR_DIR...\n", argv[0]);
        return 2;
    }
    std::vector<fs::path> inputs;
    for (int i = 1; i < argc; ++i) {
        const fs::path arg(argv[i]);
        std::error_code ec;
        if (fs::is_directory(arg, ec)) {
            std::vector<fs::path> found;
            for (fs::recursive_directory_iterator it(arg, ec), end; !ec && it != end; it.increment(ec))
                if (it->is_regular_file(ec)) found.push_back(it->path());
            if (ec) {
                std::fprintf(stderr, "%s: %s\n", argv[i], ec.message().c_str());
                return 2;
            }
            std::sort(found.begin(), found.end());
            inputs.insert(inputs.end(), found.begin(), found.end());
        } else if (fs::is_regular_file(arg, ec)) {
            inputs.push_back(arg);
        } else {
            std::fprintf(stderr, "%s: no such file or directory\n", argv[i]);
            return 2;
        }
    }

    using Clock = std::chrono::steady_clock;
    std::vector<std::pair<double, std::string>> times;
    std::vector<uint8_t> bytes;
    const auto start = Clock::now();
    for (const fs::path& p : inputs) {
        if (!readFile(p, bytes)) {
            std::fprintf(stderr, "%s: cannot read\n", p.string().c_str());
            return 2;
        }
        // Tell which input is running, so a crash names its file.
        std::fprintf(stderr, "running %s (%zu bytes)\n", p.string().c_str(), bytes.size());
        const auto t0 = Clock::now();
        static const uint8_t kEmpty = 0;  // libFuzzer never passes a null pointer either
        LLVMFuzzerTestOneInput(bytes.empty() ? &kEmpty : bytes.data(), bytes.size());
        times.emplace_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count(), p.string());
    }
    const double total = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
    std::sort(times.begin(), times.end(), std::greater<>());
    std::printf("ran %zu inputs in %.1f ms\n", inputs.size(), total);
    for (size_t i = 0; i < std::min<size_t>(3, times.size()); ++i)
        std::printf("  slowest: %.2f ms %s\n", times[i].first, times[i].second.c_str());
    return 0;
}
