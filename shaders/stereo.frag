// The stereo frame from the two eyes' images, texel for texel as the CPU's
// composeStereo (boldcast/stereo.h) makes it: side by side, top-bottom (the left eye on
// top: GL's upper rows) or red-cyan from the eyes' Rec.709 luma, in the same integers.
uniform sampler2D uLeft;
uniform sampler2D uRight;
uniform int uLayout;     // StereoLayout: 1 sbs, 2 top-bottom, 3 anaglyph
uniform ivec2 uEyeSize;  // each eye's image, pixels
layout(location = 0) out vec4 outColour;

int luma709(vec4 c) {
    ivec3 b = ivec3(round(c.rgb * 255.0));
    return (2126 * b.r + 7152 * b.g + 722 * b.b + 5000) / 10000;
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    if (uLayout == 1) {
        outColour = p.x < uEyeSize.x ? texelFetch(uLeft, p, 0) : texelFetch(uRight, p - ivec2(uEyeSize.x, 0), 0);
    } else if (uLayout == 2) {
        outColour = p.y >= uEyeSize.y ? texelFetch(uLeft, p - ivec2(0, uEyeSize.y), 0) : texelFetch(uRight, p, 0);
    } else {
        vec4 l = texelFetch(uLeft, p, 0), r = texelFetch(uRight, p, 0);
        float yr = float(luma709(r)) / 255.0;
        outColour = vec4(float(luma709(l)) / 255.0, yr, yr, max(l.a, r.a));
    }
}
