#include "boldcast/gl_stereo.h"

#include "gl/gl_api.h"

#include <string>
#include <vector>

#include "gl/program.h"
#include "gl/shader_sources.h"

namespace boldcast {

GlStereo::GlStereo() {
    program_ = gl::buildProgram({{"fullscreen.vert", gl::embeddedSource("fullscreen.vert")}},
                                {{"stereo.frag", gl::embeddedSource("stereo.frag")}});
    glUseProgram(program_);
    glUniform1i(glGetUniformLocation(program_, "uLeft"), 0);
    glUniform1i(glGetUniformLocation(program_, "uRight"), 1);
    layoutUniform_ = glGetUniformLocation(program_, "uLayout");
    eyeSizeUniform_ = glGetUniformLocation(program_, "uEyeSize");
    glUseProgram(0);
    // The core profile draws nothing without a vertex array bound, even one with no attributes.
    glGenVertexArrays(1, &vao_);
    glGenFramebuffers(2, fbo_);
    glGenTextures(2, texture_);
}

GlStereo::~GlStereo() {
    glDeleteTextures(2, texture_);
    glDeleteFramebuffers(2, fbo_);
    glDeleteVertexArrays(1, &vao_);
    glDeleteProgram(program_);
}

void GlStereo::resize(int width, int height) {
    if (width == width_ && height == height_) return;
    for (int e = 0; e < 2; ++e) {
        glBindTexture(GL_TEXTURE_2D, texture_[e]);
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, width, height, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        glBindFramebuffer(GL_FRAMEBUFFER, fbo_[e]);
        glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, texture_[e], 0);
        const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
        glBindFramebuffer(GL_FRAMEBUFFER, 0);
        glBindTexture(GL_TEXTURE_2D, 0);
        if (status != GL_FRAMEBUFFER_COMPLETE)
            throw GlError("a stereo eye's " + std::to_string(width) + "x" + std::to_string(height) +
                          " RGBA8 render target is incomplete (framebuffer status " + std::to_string(status) + ")");
    }
    width_ = width;
    height_ = height;
}

void GlStereo::draw(GlRenderer& renderer, const RenderSettings& frame, const StereoSettings& stereo, unsigned fbo, RenderStats* stats) {
    const RenderSettings eyes[2] = {eyeSettings(frame, stereo, Eye::Left), eyeSettings(frame, stereo, Eye::Right)};
    resize(eyes[0].width, eyes[0].height);
    double ms = 0.0;
    RenderStats eyeStats;
    uint64_t pixelsRedrawn = 0;
    bool reused = true;
    for (int e = 0; e < 2; ++e) {
        glBindFramebuffer(GL_FRAMEBUFFER, fbo_[e]);
        glViewport(0, 0, eyes[e].width, eyes[e].height);
        glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
        glClear(GL_COLOR_BUFFER_BIT);
        renderer.draw(eyes[e], fbo_[e], stats ? &eyeStats : nullptr);
        ms += eyeStats.milliseconds;
        pixelsRedrawn += eyeStats.pixelsRedrawn;
        reused = reused && eyeStats.reused;
    }
    glBindFramebuffer(GL_FRAMEBUFFER, fbo);
    glViewport(0, 0, frame.width, frame.height);
    glDisable(GL_BLEND);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_SCISSOR_TEST);
    glDisable(GL_CULL_FACE);
    glUseProgram(program_);
    glUniform1i(layoutUniform_, static_cast<int>(stereo.layout));
    glUniform2i(eyeSizeUniform_, eyes[0].width, eyes[0].height);
    for (int e = 0; e < 2; ++e) {
        glActiveTexture(GL_TEXTURE0 + static_cast<GLenum>(e));
        glBindTexture(GL_TEXTURE_2D, texture_[e]);
    }
    glBindVertexArray(vao_);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glBindVertexArray(0);
    for (int e = 1; e >= 0; --e) {
        glActiveTexture(GL_TEXTURE0 + static_cast<GLenum>(e));
        glBindTexture(GL_TEXTURE_2D, 0);
    }
    glUseProgram(0);
    if (stats) {
        *stats = eyeStats;
        stats->milliseconds = ms;
        // Of the frame's pixels, as the CPU's renderStereo counts them (an anaglyph's are two eyes' each).
        stats->pixelsRedrawn = stereo.layout == StereoLayout::Anaglyph ? (pixelsRedrawn + 1) / 2 : pixelsRedrawn;
        stats->reused = reused;
    }
}

void renderStereo(GlRenderer& renderer, const RenderSettings& frame, const StereoSettings& stereo, uint8_t* rgba, RenderStats* stats) {
    if (!stereo.on()) {
        renderer.render(frame, rgba, stats);
        return;
    }
    std::vector<uint8_t> eyes[2];
    RenderStats sum;
    sum.reused = true;
    for (int e = 0; e < 2; ++e) {
        const RenderSettings s = eyeSettings(frame, stereo, e == 0 ? Eye::Left : Eye::Right);
        eyes[e].resize(static_cast<size_t>(s.width) * s.height * 4);
        RenderStats eye;
        renderer.render(s, eyes[e].data(), stats ? &eye : nullptr);
        sum.rays += eye.rays;
        sum.samples += eye.samples;
        sum.zeroOpacitySamples += eye.zeroOpacitySamples;
        sum.bricksVisibleFraction += eye.bricksVisibleFraction / 2.0;
        sum.milliseconds += eye.milliseconds;
        sum.pixelsRedrawn += eye.pixelsRedrawn;
        sum.reused = sum.reused && eye.reused;
    }
    if (stereo.layout == StereoLayout::Anaglyph) sum.pixelsRedrawn = (sum.pixelsRedrawn + 1) / 2;
    composeStereo(stereo.layout, eyes[0].data(), eyes[1].data(), frame.width, frame.height, rgba);
    if (stats) *stats = sum;
}

}  // namespace boldcast
