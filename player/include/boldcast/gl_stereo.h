// Stereo frames through the GL renderer (boldcast/stereo.h): each eye drawn by
// GlRenderer::draw, with its own settings through the same renderer, into a target of
// the eye's size, then the two composed into the frame by a full-screen pass that
// gives the bytes of the CPU's composeStereo. OpenGL 3.3 or, built with BOLDCAST_GLES,
// WebGL2; every call needs the context the object was made in to be current.
#pragma once

#include "boldcast/gl_renderer.h"
#include "boldcast/stereo.h"

namespace boldcast {

class GlStereo {
public:
    // Builds the composition program; throws ShaderError when it does not build.
    GlStereo();
    ~GlStereo();
    GlStereo(const GlStereo&) = delete;
    GlStereo& operator=(const GlStereo&) = delete;

    // Draws frame.width × frame.height pixels of the stereo frame into framebuffer `fbo`
    // (0: the window's) at its origin, premultiplied RGBA as GlRenderer::draw's. stats
    // (optional): in `milliseconds` the sum of both eyes' GlRenderer::draw times. The
    // layout must not be off (eyeSettings' checks, SettingsError).
    void draw(GlRenderer& renderer, const RenderSettings& frame, const StereoSettings& stereo, unsigned fbo,
              RenderStats* stats = nullptr);

private:
    void resize(int width, int height);
    unsigned program_ = 0, vao_ = 0;
    unsigned fbo_[2] = {0, 0}, texture_[2] = {0, 0};
    int width_ = 0, height_ = 0;
    int layoutUniform_ = -1, eyeSizeUniform_ = -1;
};

// The stereo frame read back (row 0 at the top): each eye by GlRenderer::render, composed
// on the CPU by composeStereo (the same bytes as GlStereo::draw's pass). stats: both eyes'
// counts summed, the mean of their visible-brick fractions, their GPU times summed. With
// the layout off, one mono render.
void renderStereo(GlRenderer& renderer, const RenderSettings& frame, const StereoSettings& stereo, uint8_t* rgba,
                  RenderStats* stats = nullptr);

}  // namespace boldcast
