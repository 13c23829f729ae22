#include "gl/program.h"

#include "gl/gl_api.h"

#include <cctype>
#include <sstream>

#include "boldcast/gl_renderer.h"
#include "gl/shader_sources.h"

namespace boldcast::gl {

const char* embeddedSource(const std::string& name) {
    for (int i = 0; i < kEmbeddedSourceCount; ++i)
        if (name == kEmbeddedSources[i].name) return kEmbeddedSources[i].text;
    throw ShaderError(name + ": no such embedded shader source");
}

std::string joinSources(const std::vector<SourcePart>& parts) {
    std::string out = kGlslPreamble;
    for (size_t i = 0; i < parts.size(); ++i) {
        out += "#line " + std::to_string(i * kLineStride + 1) + " " + std::to_string(i) + "\n";
        for (const char ch : parts[i].text) out += static_cast<unsigned char>(ch) < 0x80 ? ch : ' ';
        if (!parts[i].text.empty() && parts[i].text.back() != '\n') out += '\n';
    }
    return out;
}

namespace {

// Reads an unsigned number at s[i], advancing i; false when there is none.
bool number(const std::string& s, size_t& i, size_t& value) {
    if (i >= s.size() || !std::isdigit(static_cast<unsigned char>(s[i]))) return false;
    value = 0;
    while (i < s.size() && std::isdigit(static_cast<unsigned char>(s[i]))) value = value * 10 + static_cast<size_t>(s[i++] - '0');
    return true;
}

}  // namespace

std::string mapLog(const std::string& log, const std::vector<SourcePart>& parts) {
    std::istringstream in(log);
    std::string line, out;
    while (std::getline(in, line)) {
        // The first "N:LINE" or "N(LINE)" of the line, after an optional "ERROR: " or "WARNING: ".
        size_t start = 0;
        for (const char* prefix : {"ERROR: ", "WARNING: "}) {
            const std::string p = prefix;
            if (line.compare(0, p.size(), p) == 0) start = p.size();
        }
        size_t i = start, src = 0, ln = 0;
        bool mapped = false;
        if (number(line, i, src) && i < line.size() && (line[i] == ':' || line[i] == '(')) {
            const char open = line[i++];
            size_t end = i;
            if (number(line, end, ln) && (open == ':' || (end < line.size() && line[end] == ')'))) {
                const size_t p = ln / kLineStride;
                if (p < parts.size() && ln % kLineStride > 0) {
                    if (open == '(') ++end;
                    out += line.substr(0, start) + parts[p].name + ":" + std::to_string(ln % kLineStride) + line.substr(end) + "\n";
                    mapped = true;
                }
            }
        }
        if (!mapped) out += line + "\n";
    }
    while (!out.empty() && out.back() == '\n') out.pop_back();
    return out;
}

namespace {

unsigned compileStage(GLenum stage, const std::vector<SourcePart>& parts) {
    const std::string src = joinSources(parts);
    const GLuint s = glCreateShader(stage);
    const char* text = src.c_str();
    glShaderSource(s, 1, &text, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
        GLint len = 0;
        glGetShaderiv(s, GL_INFO_LOG_LENGTH, &len);
        std::string log(static_cast<size_t>(len > 0 ? len : 1), '\0');
        glGetShaderInfoLog(s, static_cast<GLsizei>(log.size()), nullptr, log.data());
        log.resize(std::char_traits<char>::length(log.c_str()));
        glDeleteShader(s);
        std::string names;
        for (const SourcePart& p : parts) names += (names.empty() ? "" : " + ") + p.name;
        throw ShaderError("shader " + names + " did not compile:\n" + mapLog(log, parts));
    }
    return s;
}

}  // namespace

unsigned buildProgram(const std::vector<SourcePart>& vertex, const std::vector<SourcePart>& fragment) {
    const GLuint vs = compileStage(GL_VERTEX_SHADER, vertex);
    GLuint fs = 0;
    try {
        fs = compileStage(GL_FRAGMENT_SHADER, fragment);
    } catch (...) {
        glDeleteShader(vs);
        throw;
    }
    const GLuint prog = glCreateProgram();
    glAttachShader(prog, vs);
    glAttachShader(prog, fs);
    glLinkProgram(prog);
    glDeleteShader(vs);
    glDeleteShader(fs);
    GLint ok = 0;
    glGetProgramiv(prog, GL_LINK_STATUS, &ok);
    if (!ok) {
        GLint len = 0;
        glGetProgramiv(prog, GL_INFO_LOG_LENGTH, &len);
        std::string log(static_cast<size_t>(len > 0 ? len : 1), '\0');
        glGetProgramInfoLog(prog, static_cast<GLsizei>(log.size()), nullptr, log.data());
        log.resize(std::char_traits<char>::length(log.c_str()));
        glDeleteProgram(prog);
        throw ShaderError("shader program " + (fragment.empty() ? std::string() : fragment.back().name) + " did not link:\n" + log);
    }
    return prog;
}

}  // namespace boldcast::gl
