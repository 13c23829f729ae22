#include "annotation_overlay.h"

#include <imgui.h>

#include <cfloat>

namespace boldcast::app {

namespace {

ImU32 colourOf(const Rgba8& c) { return IM_COL32(c[0], c[1], c[2], c[3]); }

}  // namespace

void drawAnnotationOverlay(ImDrawList& list, const AnnotationLayout& layout, float framebufferScale) {
    const float k = framebufferScale > 0 ? 1.0f / framebufferScale : 1.0f;
    for (const AnnotationFill& f : layout.fills)
        list.AddRectFilled(ImVec2(f.rect.x * k, f.rect.y * k), ImVec2((f.rect.x + f.rect.w) * k, (f.rect.y + f.rect.h) * k),
                           colourOf(f.colour));
    ImFont* font = ImGui::GetFont();
    for (const AnnotationText& t : layout.texts) {
        const float size = t.size * k;
        const ImVec2 box = font->CalcTextSizeA(size, FLT_MAX, 0.0f, t.text.c_str());
        const float x = t.x * k - (t.alignX == AlignX::Left ? 0.0f : t.alignX == AlignX::Centre ? box.x / 2 : box.x);
        const float y = t.y * k - (t.alignY == AlignY::Top ? 0.0f : t.alignY == AlignY::Centre ? box.y / 2 : box.y);
        if (t.shadow[3] > 0) list.AddText(font, size, ImVec2(x + 1, y + 1), colourOf(t.shadow), t.text.c_str());
        list.AddText(font, size, ImVec2(x, y), colourOf(t.colour), t.text.c_str());
    }
}

}  // namespace boldcast::app
