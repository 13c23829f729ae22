// The scene as text, the names and forms every front end reads (`boldcast render`'s
// flags, the web player's URL): modes, blends, comma-separated numbers, thresholds and
// clip planes. Errors are FormatError(field, "", value, reason) under the front end's
// own name for the field ("--clip", "clip").
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "boldcast/raycast.h"

namespace boldcast {

// Indexed by shared::kMode*.
inline constexpr const char* kModeNames[] = {"combined", "structural", "activity", "mip", "minip"};

int modeFromName(const std::string& name, const std::string& field);
// "additive" or "over" (activity over anatomy).
int blendFromName(const std::string& name, const std::string& field);
// "A,B,C" -> numbers; errors name the part that is not a finite number, or the wrong count.
std::vector<double> parseNumbers(const std::string& text, const std::string& field, size_t minCount, size_t maxCount);
// POS[,NEG]: one value for both signs, or one each.
void parseThreshold(const std::string& text, const std::string& field, double& positive, double& negative);
// NX,NY,NZ,OFFSET (world mm), the normal not zero.
ClipPlane parseClipPlane(const std::string& text, const std::string& field);

}  // namespace boldcast
