// MD5 (RFC 1321) of a byte range, as a lowercase hex string; tests compare voxel bytes to published digests.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace boldcast::test {
std::string md5Hex(const uint8_t* data, size_t size);
}
