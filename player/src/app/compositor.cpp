#include "compositor.h"

#include <GL/gl.h>
#include <GL/glext.h>

#include <cstdio>
#include <string>

#include "boldcast/gl_renderer.h"

namespace boldcast::app {

namespace {

// A triangle covering the viewport, its corners from the vertex id (no buffers).
const char* const kVertexShader = R"(#version 330 core
out vec2 uv;
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    uv = p;
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
)";

// The renderer's colour is premultiplied: over the background it is bg·(1 − a) + c.
const char* const kFragmentShader = R"(#version 330 core
in vec2 uv;
uniform sampler2D image;
uniform vec3 background;
out vec4 colour;
void main() {
    vec4 c = texture(image, uv);
    colour = vec4(background * (1.0 - c.a) + c.rgb, 1.0);
}
)";

std::string infoLog(GLuint object, bool isProgram) {
    GLint length = 0;
    if (isProgram) glGetProgramiv(object, GL_INFO_LOG_LENGTH, &length);
    else glGetShaderiv(object, GL_INFO_LOG_LENGTH, &length);
    std::string log(static_cast<size_t>(length > 1 ? length : 1), '\0');
    if (isProgram) glGetProgramInfoLog(object, length, nullptr, log.data());
    else glGetShaderInfoLog(object, length, nullptr, log.data());
    while (!log.empty() && (log.back() == '\0' || log.back() == '\n')) log.pop_back();
    return log;
}

GLuint compile(GLenum kind, const char* source, const char* name) {
    const GLuint shader = glCreateShader(kind);
    glShaderSource(shader, 1, &source, nullptr);
    glCompileShader(shader);
    GLint ok = GL_FALSE;
    glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        const std::string log = infoLog(shader, false);
        glDeleteShader(shader);
        throw ShaderError(std::string("player ") + name + " shader: " + log);
    }
    return shader;
}

std::string hex(GLenum value) {
    char text[16];
    std::snprintf(text, sizeof text, "0x%04x", value);
    return text;
}

}  // namespace

Compositor::Compositor() {
    const GLuint vs = compile(GL_VERTEX_SHADER, kVertexShader, "composite vertex");
    GLuint fs = 0;
    try {
        fs = compile(GL_FRAGMENT_SHADER, kFragmentShader, "composite fragment");
    } catch (...) {
        glDeleteShader(vs);
        throw;
    }
    program_ = glCreateProgram();
    glAttachShader(program_, vs);
    glAttachShader(program_, fs);
    glLinkProgram(program_);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint ok = GL_FALSE;
    glGetProgramiv(program_, GL_LINK_STATUS, &ok);
    if (!ok) {
        const std::string log = infoLog(program_, true);
        glDeleteProgram(program_);
        throw ShaderError("player composite program: " + log);
    }
    glUseProgram(program_);
    glUniform1i(glGetUniformLocation(program_, "image"), 0);
    backgroundUniform_ = glGetUniformLocation(program_, "background");
    glUseProgram(0);
    // The core profile draws nothing without a vertex array bound, even one with no attributes.
    glGenVertexArrays(1, &vao_);
    glGenFramebuffers(1, &fbo_);
    glGenTextures(1, &texture_);
}

Compositor::~Compositor() {
    glDeleteTextures(1, &texture_);
    glDeleteFramebuffers(1, &fbo_);
    glDeleteVertexArrays(1, &vao_);
    glDeleteProgram(program_);
}

void Compositor::resize(int width, int height) {
    if (width == width_ && height == height_) return;
    glBindTexture(GL_TEXTURE_2D, texture_);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, width, height, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glBindTexture(GL_TEXTURE_2D, 0);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, texture_, 0);
    const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    if (status != GL_FRAMEBUFFER_COMPLETE)
        throw GlError("the player's " + std::to_string(width) + "x" + std::to_string(height) +
                      " RGBA8 render target is incomplete (framebuffer status " + hex(status) + ")");
    width_ = width;
    height_ = height;
}

void Compositor::present(int width, int height, int imageX, int imageWidth, const std::array<float, 3>& background,
                         bool withImage) const {
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glViewport(0, 0, width, height);
    glDisable(GL_BLEND);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_SCISSOR_TEST);
    glDisable(GL_CULL_FACE);
    glClearColor(background[0], background[1], background[2], 1.0f);
    glClear(GL_COLOR_BUFFER_BIT);
    if (!withImage || width_ == 0) return;
    glViewport(imageX, 0, imageWidth, height);
    glUseProgram(program_);
    glUniform3f(backgroundUniform_, background[0], background[1], background[2]);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, texture_);
    glBindVertexArray(vao_);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glBindVertexArray(0);
    glBindTexture(GL_TEXTURE_2D, 0);
    glUseProgram(0);
}

}  // namespace boldcast::app
