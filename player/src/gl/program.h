// Building GLSL programs from named parts, so that compile errors point home:
// the parts are joined after the preamble (kGlslPreamble: `#version 330 core`, or for
// GLSL ES `#version 300 es` and the precision lines), part N behind a
// `#line N·kLineStride+1 N` directive, and the positions in a failed compile's log
// are mapped back to "name:LINE". The part is read from the line number, not the
// source-string number, because some drivers (Mesa, for errors found after
// parsing) report source 0 whatever the directive said.
#pragma once

#include <string>
#include <vector>

namespace boldcast::gl {

constexpr size_t kLineStride = 100000;  // more lines than any one part has

struct SourcePart {
    std::string name;  // reported in errors, e.g. "composite.frag"
    std::string text;
};

// The joined source of one stage (bytes outside ASCII, which GLSL does not allow,
// become spaces; line numbers are unchanged).
std::string joinSources(const std::vector<SourcePart>& parts);
// The log with each "N:LINE" position rewritten as "name:LINE" (several drivers'
// formats: Mesa "0:12(3): error", NVIDIA "0(12) : error", others "ERROR: 0:12:").
// A line number that names no part is left as it is.
std::string mapLog(const std::string& log, const std::vector<SourcePart>& parts);
// Compiles and links a program; throws ShaderError with the mapped log of the first
// stage that fails, or the link log. Needs a current GL 3.3 (or ES 3.0) context.
unsigned buildProgram(const std::vector<SourcePart>& vertex, const std::vector<SourcePart>& fragment);

}  // namespace boldcast::gl
