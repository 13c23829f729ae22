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
extern const int kEmbeddedSourceCount;

// The embedded file of that name; throws ShaderError when there is none.
const char* embeddedSource(const std::string& name);

}  // namespace boldcast::gl
