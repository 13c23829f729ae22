// The GL API the backend is written against: OpenGL 3.3 core on the desktop, OpenGL
// ES 3.0 (WebGL2, through emscripten) where BOLDCAST_GLES is defined. The few places
// where the two differ are marked `#ifdef BOLDCAST_GLES` in gl_renderer.cpp.
#pragma once

#ifdef BOLDCAST_GLES
#include <GLES3/gl3.h>
#else
#include <GL/glcorearb.h>
#endif
