// Colour lookup tables: built-in maps and ImageJ/MRIcron .lut files.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace boldcast {

// 256 RGB entries, 0..255 each; entry 0 is the colour of the lowest value.
struct ColourLut {
    std::string name;
    std::array<std::array<uint8_t, 3>, 256> rgb{};
};

// Built-in tables by name: "gray", "nih" (NIH Image's "Fire"-like spectrum as
// in MRIcron's NIH.lut), "hot", "winter", "warm", "cool", "redyell", "bluegrn".
// Throws boldcast::Error listing the known names for an unknown one.
ColourLut builtinLut(const std::string& name);
std::vector<std::string> builtinLutNames();

// Reads a .lut file: binary 768 bytes (256 R, then 256 G, then 256 B, as
// MRIcron and ImageJ write), binary 800 bytes (a 32-byte NIH header then the
// 768), or text (ImageJ: 256 lines of "R G B" or "index R G B", tab or space
// separated, an optional header line). Errors name the file, the line and the value.
ColourLut readLutFile(const std::string& path);

// A name of a built-in table, or a path to a .lut file (anything containing
// '/' or ending in .lut); names are also looked up in /usr/share/mricron/lut.
ColourLut resolveLut(const std::string& nameOrPath);

}  // namespace boldcast
