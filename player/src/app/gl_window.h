// GLFW and the OpenGL 3.3 core context both player modes draw in.
#pragma once

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <string>

namespace boldcast::app {

// GLFW for the life of the object. Throws GlError (with GLFW's reason: no
// display, ...) when it cannot start.
class GlfwSession {
public:
    GlfwSession();
    ~GlfwSession();
    GlfwSession(const GlfwSession&) = delete;
    GlfwSession& operator=(const GlfwSession&) = delete;
};

// A window with an OpenGL 3.3 core, forward-compatible context, made current.
// Throws GlError saying what the display offers when it has no such context.
class GlWindow {
public:
    GlWindow(int width, int height, const std::string& title, bool visible);
    ~GlWindow();
    GlWindow(const GlWindow&) = delete;
    GlWindow& operator=(const GlWindow&) = delete;
    GLFWwindow* get() const { return window_; }

private:
    GLFWwindow* window_ = nullptr;
};

}  // namespace boldcast::app
