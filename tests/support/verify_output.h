// Checks a .bcv as `boldcast verify OUT.bcv --against OUT.vdb` does, through the
// same library calls: every section's checksum, the brick, octree and activity
// invariants, and (with a .vdb) the same grids and volumes in both. For the
// tests of everything that writes them; needs boldcast_vdb linked.
#pragma once

#include <catch2/catch.hpp>
#include <memory>
#include <string>

#include "boldcast/bcv.h"
#include "boldcast/bcv_vdb.h"
#include "boldcast/json.h"

namespace boldcast::test {

inline void verifyOutput(const std::string& bcvPath, const std::string& vdbPath = "") {
    INFO("boldcast verify " << bcvPath << (vdbPath.empty() ? "" : " --against " + vdbPath));
    std::shared_ptr<const BcvFile> f;
    REQUIRE_NOTHROW(f = BcvFile::open(bcvPath));
    REQUIRE_NOTHROW(f->verifyChecksums());
    REQUIRE_NOTHROW(verifyBcvInvariants(*f));
    if (vdbPath.empty()) return;
    Json s;
    REQUIRE_NOTHROW(s = verifyBcvAgainstVdb(*f, vdbPath));
    // Every voxel of every step compared (and the structural's active voxels).
    CHECK(s["timesteps"].asInt() == f->timesteps());
    CHECK(static_cast<uint64_t>(s["voxels_compared"].asInt()) >=
          static_cast<uint64_t>(f->timesteps()) * f->functionalGrid().voxelCount());
}

}  // namespace boldcast::test
