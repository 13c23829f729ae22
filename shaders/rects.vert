// The rectangles of pixels a reused frame redraws, as triangles in clip space (from the host).
layout(location = 0) in vec2 aPosition;
void main() { gl_Position = vec4(aPosition, 0.0, 1.0); }
