// GLFW start-up and the context check: the player needs OpenGL 3.3 core, and
// when the display cannot give it, the message says what it offers instead.
#include "gl_window.h"

#include <GL/gl.h>

#include "boldcast/gl_renderer.h"

namespace boldcast::app {

namespace {

// GLFW reports errors through a callback; the last one goes into our messages.
std::string& lastGlfwError() {
    static std::string error;
    return error;
}

void keepGlfwError(int code, const char* description) {
    lastGlfwError() = std::string(description ? description : "unknown GLFW error") + " (GLFW error " +
                      std::to_string(code) + ")";
}

std::string glString(GLenum name) {
    const auto* s = reinterpret_cast<const char*>(glGetString(name));
    return s ? s : "unknown";
}

// What a context with GLFW's default hints (the newest compatibility or legacy
// context the display gives) reports, for the message when 3.3 core fails.
std::string offeredContext() {
    glfwDefaultWindowHints();
    glfwWindowHint(GLFW_VISIBLE, GLFW_FALSE);
    GLFWwindow* probe = glfwCreateWindow(16, 16, "boldcast-player probe", nullptr, nullptr);
    if (!probe) return "no OpenGL context at all";
    glfwMakeContextCurrent(probe);
    const std::string offered = "OpenGL " + glString(GL_VERSION) + " on " + glString(GL_RENDERER);
    glfwMakeContextCurrent(nullptr);
    glfwDestroyWindow(probe);
    return offered;
}

}  // namespace

GlfwSession::GlfwSession() {
    glfwSetErrorCallback(keepGlfwError);
    if (!glfwInit())
        throw GlError("cannot start GLFW: " + lastGlfwError() +
                      "; the player needs a display (for --offscreen without one, run it under xvfb-run)");
}

GlfwSession::~GlfwSession() { glfwTerminate(); }

GlWindow::GlWindow(int width, int height, const std::string& title, bool visible) {
    glfwDefaultWindowHints();
    glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
    glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
    glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
    glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
    glfwWindowHint(GLFW_VISIBLE, visible ? GLFW_TRUE : GLFW_FALSE);
    // Where the system scales by DPI itself (X11, Windows), the window grows with the
    // monitor's content scale; either way the framebuffer size is in pixels.
    glfwWindowHint(GLFW_SCALE_TO_MONITOR, GLFW_TRUE);
    window_ = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
    if (!window_) {
        const std::string why = lastGlfwError();
        throw GlError("OpenGL 3.3 core is needed; this display offers " + offeredContext() + " (" + why + ")");
    }
    glfwMakeContextCurrent(window_);
}

GlWindow::~GlWindow() {
    glfwMakeContextCurrent(nullptr);
    glfwDestroyWindow(window_);
}

}  // namespace boldcast::app
