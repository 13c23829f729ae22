// The group rows that participants' pages made in this process keep for the index.
#include <filesystem>
#include <map>
#include <mutex>
#include <system_error>

#include "report_parts.h"

namespace boldcast::report {

namespace {

struct Kept {
    uintmax_t size = 0;
    std::filesystem::file_time_type time;
    RowFigures figures;
};

std::mutex keptMutex;
std::map<std::string, Kept> kept;

// The file's size and modification time, or false when it cannot be read.
bool stamp(const std::string& path, uintmax_t& size, std::filesystem::file_time_type& time) {
    std::error_code ec;
    size = std::filesystem::file_size(path, ec);
    if (ec) return false;
    time = std::filesystem::last_write_time(path, ec);
    return !ec;
}

}  // namespace

void keepRowFigures(const std::string& bcvPath, const RowFigures& figures) {
    Kept k;
    if (!stamp(bcvPath, k.size, k.time)) return;
    k.figures = figures;
    const std::lock_guard<std::mutex> lock(keptMutex);
    kept[bcvPath] = std::move(k);
}

bool keptRowFigures(const std::string& bcvPath, RowFigures& figures) {
    uintmax_t size = 0;
    std::filesystem::file_time_type time;
    if (!stamp(bcvPath, size, time)) return false;
    const std::lock_guard<std::mutex> lock(keptMutex);
    const auto it = kept.find(bcvPath);
    if (it == kept.end() || it->second.size != size || it->second.time != time) return false;
    figures = it->second.figures;
    return true;
}

}  // namespace boldcast::report
