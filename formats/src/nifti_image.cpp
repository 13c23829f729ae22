// Voxel storage and value access (raw and scaled) for NiftiImage.
#include <cmath>
#include <cstring>
#include <limits>
#include <type_traits>
#include <exception>
#include <mutex>
#include <thread>

#include "boldcast/error.h"
#include "boldcast/nifti.h"
#include "byteswap.h"
#include "boldcast/large_buffer.h"

namespace boldcast {

NiftiImage::NiftiImage(NiftiHeader h, std::vector<uint8_t> nativeVoxels) : header(std::move(h)) {
    if (nativeVoxels.size() != header.dataBytes())
        throw Error("NiftiImage: " + toString(nativeVoxels.size()) + " voxel bytes given, header describes " +
                    toString(header.dataBytes()));
    header.byteOrder = nativeByteOrder();
    setOwned(std::move(nativeVoxels), true);
}

void NiftiImage::setMapped(std::shared_ptr<const void> owner, const uint8_t* data, size_t size) {
    owner_ = std::move(owner);
    owned_.clear();
    data_ = data;
    size_ = size;
    mapped_ = true;
    native_ = !(header.byteOrder != nativeByteOrder() && bytesPerComponent(header.datatype) > 1);
}

void NiftiImage::setOwned(std::vector<uint8_t> data, bool native) {
    owner_.reset();
    owned_ = std::move(data);
    data_ = owned_.data();
    size_ = owned_.size();
    mapped_ = false;
    native_ = native || bytesPerComponent(header.datatype) == 1;
}

bool NiftiImage::needsSwap() const { return !native_; }

void NiftiImage::toNativeByteOrder() {
    if (native_) return;
    std::vector<uint8_t> copy;
    if (mapped_) {
        resizeLarge(copy, size_);
        std::memcpy(copy.data(), data_, size_);
    } else {
        copy = std::move(owned_);
    }
    const int width = bytesPerComponent(header.datatype);
    swapUnits(copy.data(), copy.size() / static_cast<size_t>(width), width);
    setOwned(std::move(copy), true);
    header.byteOrder = nativeByteOrder();
}

namespace {

template <class T>
T load(const uint8_t* p, bool swap) {
    uint8_t tmp[sizeof(T)];
    std::memcpy(tmp, p, sizeof(T));
    if (swap) swapUnits(tmp, 1, static_cast<int>(sizeof(T)));
    T v;
    std::memcpy(&v, tmp, sizeof(T));
    return v;
}

double loadComponent(DataType t, const uint8_t* p, bool swap) {
    switch (t) {
        case DataType::UInt8:
        case DataType::RGB24:
        case DataType::RGBA32: return *p;
        case DataType::Int8: return static_cast<int8_t>(*p);
        case DataType::Int16: return load<int16_t>(p, swap);
        case DataType::UInt16: return load<uint16_t>(p, swap);
        case DataType::Int32: return load<int32_t>(p, swap);
        case DataType::UInt32: return load<uint32_t>(p, swap);
        case DataType::Int64: return static_cast<double>(load<int64_t>(p, swap));
        case DataType::UInt64: return static_cast<double>(load<uint64_t>(p, swap));
        case DataType::Float32:
        case DataType::Complex64: return load<float>(p, swap);
        case DataType::Float64:
        case DataType::Complex128: return load<double>(p, swap);
    }
    return 0.0;
}

// Converts values of a run of voxels; T is the stored component type. Swap and
// Scale are template parameters so that the common cases compile to tight,
// vectorisable loops.
template <class T, bool Swap, bool Scale, class Out>
void convertRunFixed(const uint8_t* src, Out* out, uint64_t count, double slope, double inter) {
    for (uint64_t i = 0; i < count; ++i) {
        T v;
        std::memcpy(&v, src + i * sizeof(T), sizeof(T));
        if constexpr (Swap) v = load<T>(src + i * sizeof(T), true);
        if constexpr (Scale) {
            out[i] = static_cast<Out>(static_cast<double>(v) * slope + inter);
        } else {
            out[i] = static_cast<Out>(v);
        }
    }
}

template <class T, class Out>
void convertRun(const uint8_t* src, Out* out, uint64_t count, bool swap, double slope, double inter, bool scale) {
    if (swap) {
        if (scale) convertRunFixed<T, true, true>(src, out, count, slope, inter);
        else convertRunFixed<T, true, false>(src, out, count, slope, inter);
    } else {
        if (scale) convertRunFixed<T, false, true>(src, out, count, slope, inter);
        else convertRunFixed<T, false, false>(src, out, count, slope, inter);
    }
}

template <class Out>
void convertValues(const NiftiImage& img, Out* out, uint64_t first, uint64_t count) {
    const NiftiHeader& h = img.header;
    if (first > img.voxelCount() || count > img.voxelCount() - first)
        throw Error(img.dataPath + ": voxel range [" + toString(first) + ", +" + toString(count) + ") outside " +
                    toString(img.voxelCount()) + " voxels");
    if (isColour(h.datatype))
        throw FormatError(img.dataPath, "datatype", dataTypeName(h.datatype),
                          "colour voxels have no scalar value; read the components instead");
    const bool swap = img.needsSwap();
    const bool scale = h.hasScaling() && !(h.sclSlope == 1.0 && h.sclInter == 0.0);
    const double s = h.slope(), b = h.inter();
    const uint8_t* src = img.bytes() + first * static_cast<uint64_t>(bytesPerVoxel(h.datatype));
    switch (h.datatype) {
        case DataType::UInt8: convertRun<uint8_t>(src, out, count, false, s, b, scale); break;
        case DataType::Int8: convertRun<int8_t>(src, out, count, false, s, b, scale); break;
        case DataType::Int16: convertRun<int16_t>(src, out, count, swap, s, b, scale); break;
        case DataType::UInt16: convertRun<uint16_t>(src, out, count, swap, s, b, scale); break;
        case DataType::Int32: convertRun<int32_t>(src, out, count, swap, s, b, scale); break;
        case DataType::UInt32: convertRun<uint32_t>(src, out, count, swap, s, b, scale); break;
        case DataType::Int64: convertRun<int64_t>(src, out, count, swap, s, b, scale); break;
        case DataType::UInt64: convertRun<uint64_t>(src, out, count, swap, s, b, scale); break;
        case DataType::Float32: convertRun<float>(src, out, count, swap, s, b, scale); break;
        case DataType::Float64: convertRun<double>(src, out, count, swap, s, b, scale); break;
        case DataType::Complex64:
        case DataType::Complex128:
            for (uint64_t i = 0; i < count; ++i) out[i] = static_cast<Out>(img.value(first + i));
            break;
        case DataType::RGB24:
        case DataType::RGBA32: break;
    }
}

}  // namespace

double NiftiImage::rawValue(uint64_t voxel, int component) const {
    const DataType t = header.datatype;
    if (voxel >= voxelCount() || component < 0 || component >= componentsPerVoxel(t))
        throw Error(dataPath + ": voxel " + toString(voxel) + " component " + toString(component) + " out of range");
    const uint8_t* p = data_ + voxel * static_cast<uint64_t>(bytesPerVoxel(t)) +
                       static_cast<uint64_t>(component) * static_cast<uint64_t>(bytesPerComponent(t));
    return loadComponent(t, p, !native_);
}

double NiftiImage::value(uint64_t voxel) const {
    const DataType t = header.datatype;
    if (isColour(t))
        throw FormatError(dataPath, "datatype", dataTypeName(t), "colour voxels have no scalar value");
    const double s = header.slope(), b = header.inter();
    if (isComplex(t)) {
        // The intercept is real: it shifts the real part only (as numpy's complex + real).
        const double re = rawValue(voxel, 0) * s + b, im = rawValue(voxel, 1) * s;
        return std::hypot(re, im);
    }
    return rawValue(voxel, 0) * s + b;
}

void NiftiImage::valuesToFloat(float* out, uint64_t first, uint64_t count) const { convertValues(*this, out, first, count); }

void NiftiImage::makeWritable() {
    toNativeByteOrder();
    if (!mapped_) return;
    std::vector<uint8_t> copy;
    resizeLarge(copy, size_);
    std::memcpy(copy.data(), data_, size_);
    setOwned(std::move(copy), true);
}

namespace {

template <class T>
uint64_t storeRun(const float* in, uint8_t* dst, uint64_t count, double slope, double inter) {
    uint64_t clamped = 0;
    for (uint64_t i = 0; i < count; ++i) {
        const double raw = (static_cast<double>(in[i]) - inter) / slope;
        T v;
        if constexpr (std::is_integral_v<T>) {
            constexpr double lo = static_cast<double>(std::numeric_limits<T>::lowest());
            constexpr double hi = static_cast<double>(std::numeric_limits<T>::max());
            if (!std::isfinite(raw)) {
                v = 0;
                ++clamped;
            } else {
                const double r = std::nearbyint(raw);
                if (r < lo || r > hi) ++clamped;
                // The 64-bit types' max is not a double: compare, then convert what fits.
                v = r <= lo ? std::numeric_limits<T>::lowest() : r >= hi ? std::numeric_limits<T>::max() : static_cast<T>(r);
            }
        } else {
            if (!std::isfinite(raw) && std::isfinite(in[i])) ++clamped;
            v = static_cast<T>(raw);
        }
        std::memcpy(dst + i * sizeof(T), &v, sizeof(T));
    }
    return clamped;
}

}  // namespace

uint64_t NiftiImage::storeValues(const float* in, uint64_t first, uint64_t count) {
    const NiftiHeader& h = header;
    if (first > voxelCount() || count > voxelCount() - first)
        throw Error(dataPath + ": voxel range [" + toString(first) + ", +" + toString(count) + ") outside " +
                    toString(voxelCount()) + " voxels");
    if (isColour(h.datatype) || isComplex(h.datatype))
        throw FormatError(dataPath, "datatype", dataTypeName(h.datatype), "only scalar voxels can be stored");
    if (mapped_ || !native_) throw Error(dataPath + ": storeValues needs makeWritable() first");
    const double s = h.slope(), b = h.inter();
    uint8_t* dst = owned_.data() + first * static_cast<uint64_t>(bytesPerVoxel(h.datatype));
    switch (h.datatype) {
        case DataType::UInt8: return storeRun<uint8_t>(in, dst, count, s, b);
        case DataType::Int8: return storeRun<int8_t>(in, dst, count, s, b);
        case DataType::Int16: return storeRun<int16_t>(in, dst, count, s, b);
        case DataType::UInt16: return storeRun<uint16_t>(in, dst, count, s, b);
        case DataType::Int32: return storeRun<int32_t>(in, dst, count, s, b);
        case DataType::UInt32: return storeRun<uint32_t>(in, dst, count, s, b);
        case DataType::Int64: return storeRun<int64_t>(in, dst, count, s, b);
        case DataType::UInt64: return storeRun<uint64_t>(in, dst, count, s, b);
        case DataType::Float32: return storeRun<float>(in, dst, count, s, b);
        case DataType::Float64: return storeRun<double>(in, dst, count, s, b);
        default: break;
    }
    return 0;
}

void NiftiImage::valuesToDouble(double* out, uint64_t first, uint64_t count) const {
    convertValues(*this, out, first, count);
}

FloatBuffer NiftiImage::toFloat32() const {
    FloatBuffer v;
    resizeLarge(v, static_cast<size_t>(voxelCount()));
    // Elementwise, so splitting across cores changes no value; worth it only for big volumes.
    const size_t n = v.size();
    const size_t threads = n >= (size_t(1) << 22) ? std::max(1u, std::min(8u, std::thread::hardware_concurrency())) : 1;
    if (threads == 1) {
        valuesToFloat(v.data(), 0, n);
        return v;
    }
    std::vector<std::thread> pool;
    std::exception_ptr failure;
    std::mutex m;
    const size_t chunk = (n + threads - 1) / threads;
    for (size_t t = 0; t < threads; ++t) {
        const size_t first = std::min(n, t * chunk), count = std::min(n, first + chunk) - first;
        pool.emplace_back([&, first, count] {
            try {
                valuesToFloat(v.data() + first, first, count);
            } catch (...) {
                std::lock_guard<std::mutex> lock(m);
                failure = std::current_exception();
            }
        });
    }
    for (auto& th : pool) th.join();
    if (failure) std::rethrow_exception(failure);
    return v;
}

}  // namespace boldcast
