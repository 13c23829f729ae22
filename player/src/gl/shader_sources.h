// The shader sources embedded at build time (cmake/EmbedShaders.cmake): every file
// of shaders/ and render_shared.h, by file name.
#pragma once

#include <string>

namespace boldcast::gl {

struct EmbeddedSource {
    const char* name;
    const char* text;
};
extern const EmbeddedSource kEmbeddedSources[];
// The lines before every stage's source, chosen when the sources were embedded
// (cmake/EmbedShaders.cmake, GLSL_ES): the version, and for GLSL ES the precisions.
extern const char* const kGlslPreamble;
extern const int kEmbeddedSourceCount;

// The embedded file of that name; throws ShaderError when there is none.
const char* embeddedSource(const std::string& name);

}  // namespace boldcast::gl
