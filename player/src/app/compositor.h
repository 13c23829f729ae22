// The app's render target and the pass that puts it on the window. GlRenderer
// draws premultiplied RGBA over a transparent background into a texture whose
// size is a fraction of the window's framebuffer (adaptive resolution); a
// full-screen triangle composites it over the background, bg·(1 − a) + c, and
// upscales it with linear filtering.
#pragma once

#include <array>

namespace boldcast::app {

class Compositor {
public:
    // Needs the GL context current. Throws ShaderError when its shaders do not build.
    Compositor();
    ~Compositor();
    Compositor(const Compositor&) = delete;
    Compositor& operator=(const Compositor&) = delete;

    // The target's size; the texture is re-made only when it changes. Throws
    // GlError when the framebuffer is incomplete.
    void resize(int width, int height);
    unsigned framebuffer() const { return fbo_; }
    int width() const { return width_; }
    int height() const { return height_; }

    // Into the window's framebuffer (width × height pixels): the background, and
    // the target over it when `withImage`, stretched over the columns imageX..imageX + imageWidth.
    void present(int width, int height, int imageX, int imageWidth, const std::array<float, 3>& background, bool withImage) const;

private:
    unsigned program_ = 0, vao_ = 0, fbo_ = 0, texture_ = 0;
    int backgroundUniform_ = -1, width_ = 0, height_ = 0;
};

}  // namespace boldcast::app
