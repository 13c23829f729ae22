// The annotation layout (boldcast/annotation.h) drawn with Dear ImGui over the volume,
// the same picture `boldcast render --annotate` writes.
#pragma once

#include "boldcast/annotation.h"

struct ImDrawList;

namespace boldcast::app {

// Draws `layout`, laid out in framebuffer pixels, into `list`, whose coordinates are
// screen units: framebufferScale framebuffer pixels to a unit (HiDPI). Text in ImGui's
// font at the layout's sizes, each over its shadow.
void drawAnnotationOverlay(ImDrawList& list, const AnnotationLayout& layout, float framebufferScale);

}  // namespace boldcast::app
