#include "boldcast/nifti_summary.h"

#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

namespace boldcast {

namespace {

struct Accumulator {
    double min = std::numeric_limits<double>::infinity();
    double max = -std::numeric_limits<double>::infinity();
    double sum = 0.0;
    uint64_t finiteOrInf = 0, nonzero = 0, nan = 0, count = 0;
    void add(double v) {
        ++count;
        if (std::isnan(v)) {
            ++nan;
            ++nonzero;
            return;
        }
        if (v != 0.0) ++nonzero;
        if (v < min) min = v;
        if (v > max) max = v;
        sum += v;
        ++finiteOrInf;
    }
};

}  // namespace

VoxelStats computeStats(const NiftiImage& image) {
    Accumulator a;
    const NiftiHeader& h = image.header;
    const uint64_t n = image.voxelCount();
    if (isColour(h.datatype)) {
        const int comps = componentsPerVoxel(h.datatype);
        for (uint64_t i = 0; i < n; ++i)
            for (int c = 0; c < comps; ++c) a.add(image.rawValue(i, c));
    } else {
        std::vector<double> chunk(1 << 16);
        for (uint64_t at = 0; at < n; at += chunk.size()) {
            const uint64_t k = std::min<uint64_t>(chunk.size(), n - at);
            image.valuesToDouble(chunk.data(), at, k);
            for (uint64_t i = 0; i < k; ++i) a.add(chunk[i]);
        }
    }
    VoxelStats s;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    s.min = a.finiteOrInf ? a.min : nan;
    s.max = a.finiteOrInf ? a.max : nan;
    s.mean = a.finiteOrInf ? a.sum / static_cast<double>(a.finiteOrInf) : nan;
    s.nonzero = a.nonzero;
    s.nan = a.nan;
    s.count = a.count;
    return s;
}

namespace {

Json affineJson(const Mat4& m) {
    Json rows = Json::array();
    for (const auto& r : m) rows.push(Json::arrayOf(r));
    return rows;
}

Json finiteOrNull(double v) { return std::isfinite(v) ? Json(v) : Json(); }

}  // namespace

Json niftiInfoJson(const NiftiImage& image, const VoxelStats* stats) {
    const NiftiHeader& h = image.header;
    Json j = Json::object();
    j.set("file", image.headerPath);
    if (image.dataPath != image.headerPath) j.set("data_file", image.dataPath);
    j.set("format", formatName(h.format));
    j.set("byte_order", h.byteOrder == ByteOrder::Little ? "little" : "big");
    Json dims = Json::array(), pixdim = Json::array();
    for (int i = 0; i < h.ndim; ++i) {
        dims.push(Json(static_cast<long long>(h.dims[i])));
        pixdim.push(Json(h.pixdim[i + 1]));
    }
    j.set("dims", dims);
    j.set("datatype", dataTypeName(h.datatype));
    j.set("bitpix", h.bitpix);
    j.set("pixdim", pixdim);
    j.set("vox_offset", static_cast<long long>(h.voxOffset));
    j.set("scl_slope", finiteOrNull(h.sclSlope));
    j.set("scl_inter", finiteOrNull(h.sclInter));
    j.set("scaled", h.hasScaling());
    j.set("qform_code", h.qformCode);
    j.set("sform_code", h.sformCode);
    j.set("affine", affineJson(h.bestAffine()));
    j.set("affine_source", h.affineSource());
    j.set("qform", affineJson(h.qformAffine()));
    j.set("sform", affineJson(h.sformAffine()));
    j.set("orientation", axisOrientation(h.bestAffine()).code());
    j.set("space_units", spaceUnitName(h.xyztUnits));
    j.set("time_units", timeUnitName(h.xyztUnits));
    const double tr = h.trSeconds();
    j.set("tr_seconds", tr >= 0 ? Json(tr) : Json());
    Json ext = Json::array();
    for (const auto& e : h.extensions) {
        Json x = Json::object();
        x.set("code", e.code);
        x.set("size", e.size);
        ext.push(x);
    }
    j.set("extensions", ext);
    j.set("description", h.description);
    j.set("intent_code", h.intentCode);
    j.set("cal_min", h.calMin);
    j.set("cal_max", h.calMax);
    if (!h.warnings.empty()) j.set("warnings", Json::arrayOf(h.warnings));
    if (stats) {
        Json s = Json::object();
        s.set("min", finiteOrNull(stats->min));
        s.set("max", finiteOrNull(stats->max));
        s.set("mean", finiteOrNull(stats->mean));
        s.set("nonzero", static_cast<unsigned long long>(stats->nonzero));
        s.set("nan", static_cast<unsigned long long>(stats->nan));
        j.set("stats", s);
    }
    return j;
}

std::string niftiInfoText(const NiftiImage& image, const VoxelStats* stats) {
    const NiftiHeader& h = image.header;
    std::ostringstream o;
    o.precision(6);
    auto row = [&](const char* key) -> std::ostringstream& {
        o << "  " << key << std::string(14 - std::string(key).size(), ' ');
        return o;
    };
    o << image.headerPath << "\n";
    if (image.dataPath != image.headerPath) row("data file") << image.dataPath << "\n";
    row("format") << formatName(h.format) << ", " << (h.byteOrder == ByteOrder::Little ? "little" : "big")
                  << "-endian\n";
    row("dims");
    for (int i = 0; i < h.ndim; ++i) o << (i ? " x " : "") << h.dims[i];
    o << "\n";
    row("datatype") << dataTypeName(h.datatype) << " (" << h.bitpix << " bits)\n";
    row("voxel size");
    for (int i = 0; i < std::min(h.ndim, 3); ++i) o << (i ? " x " : "") << h.pixdim[i + 1];
    o << " " << spaceUnitName(h.xyztUnits) << "\n";
    const double tr = h.trSeconds();
    if (tr >= 0) row("TR") << tr << " s (" << h.timepoints() << " volumes)\n";
    if (h.hasScaling()) row("scaling") << "value = " << h.sclSlope << " * stored + " << h.sclInter << "\n";
    else row("scaling") << "none\n";
    row("affine") << "from " << h.affineSource() << " (qform_code " << h.qformCode << ", sform_code " << h.sformCode
                  << "), orientation " << axisOrientation(h.bestAffine()).code() << "\n";
    const Mat4 a = h.bestAffine();
    for (int r = 0; r < 3; ++r) {
        o << "                ";
        for (int c = 0; c < 4; ++c) o << (c ? "  " : "") << a[r][c];
        o << "\n";
    }
    row("vox_offset") << h.voxOffset << "\n";
    if (!h.description.empty()) row("description") << h.description << "\n";
    for (const auto& e : h.extensions) row("extension") << "code " << e.code << ", " << e.size << " bytes\n";
    for (const auto& w : h.warnings) row("warning") << w << "\n";
    if (stats) {
        row("min / max") << stats->min << " / " << stats->max << "\n";
        row("mean") << stats->mean << "\n";
        row("non-zero") << stats->nonzero << " of " << stats->count << "\n";
        row("NaN") << stats->nan << "\n";
    }
    return o.str();
}

}  // namespace boldcast
