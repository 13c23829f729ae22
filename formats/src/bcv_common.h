// Pieces of the .bcv format that the writer, the reader and verify share.
#pragma once

#include <string>
#include <vector>

#include "boldcast/bcv_layout.h"
#include "boldcast/bricks.h"
#include "boldcast/json.h"
#include "boldcast/volume.h"

namespace boldcast {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, ".bcv structs are read in place: little-endian hosts only");

uint64_t bcvSectionAlignment(bcv::SectionKind kind);
const char* bcvKindName(uint32_t kind);  // "METADATA", ... or "UNKNOWN"
std::string bcvSectionName(const bcv::SectionEntry& e);  // "section ACTIVITY_VOLUME[17]"

// Throws FormatError(path, what + ".dims", ...) when the grid is outside the format's limits.
void checkBcvGrid(const Grid& g, const std::string& path, const std::string& what);
Json gridJson(const Grid& g);  // {"dims": [...], "affine": [[...] x4]}
Grid gridFromJson(const Json& j, const std::string& path, const std::string& what);

std::vector<uint8_t> encodeOctree(const MinMaxOctree& tree);
MinMaxOctree decodeOctree(const uint8_t* data, size_t size, const BrickGrid& bricks, const std::string& path);

}  // namespace boldcast
