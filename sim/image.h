// RGB images for the renderer (issue 7): a plain pixel buffer, a PNG writer without an image library, and a
// contact sheet of several frames. I/O only; nothing here knows OpenGL.
//
// PNG: 8-bit RGB, one IDAT of stored (uncompressed) deflate blocks, CRC-32 and Adler-32 computed here; every
// PNG reader accepts it, at the price of ~3 bytes per pixel on disk.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace shapeprobe::sim {

/// Invariant: rgb.size() == 3 * width * height; rows top to bottom, pixels left to right.
struct Image {
  int width = 0;
  int height = 0;
  std::vector<uint8_t> rgb;

  Image() = default;
  /// A width x height image filled with one colour. @pre width, height >= 0.
  Image(int width, int height, uint8_t r = 0, uint8_t g = 0, uint8_t b = 0);
  const uint8_t* at(int x, int y) const { return &rgb[3 * (static_cast<size_t>(y) * width + x)]; }
  uint8_t* at(int x, int y) { return &rgb[3 * (static_cast<size_t>(y) * width + x)]; }
};

/// The PNG file bytes of `image`. @throws std::invalid_argument for an empty or inconsistent image.
std::string EncodePng(const Image& image);

/// Writes `image` as PNG. @throws std::runtime_error naming the file that cannot be written.
void WritePng(const Image& image, const std::string& path);

/// Reads a PNG written by WritePng (8-bit RGB, stored deflate blocks only; tests read their output back).
/// @throws std::runtime_error naming the file and what is unsupported or corrupt.
Image ReadStoredPng(const std::string& path);

/// Frames side by side, `columns` per row, `gap` pixels of `background` between and around them; frames are
/// placed at the size of the first one (larger ones are cropped, smaller ones padded).
/// @pre frames non-empty, columns >= 1, gap >= 0.
Image ContactSheet(const std::vector<Image>& frames, int columns, int gap = 4, uint8_t background = 32);

}  // namespace shapeprobe::sim
