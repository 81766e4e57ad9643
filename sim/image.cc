#include "sim/image.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace shapeprobe::sim {
namespace {

constexpr size_t kMaxStoredBlock = 65535;  // deflate stored blocks hold at most 2^16 - 1 bytes
constexpr uint8_t kPngSignature[8] = {137, 80, 78, 71, 13, 10, 26, 10};

const std::array<uint32_t, 256>& CrcTable() {
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t n = 0; n < 256; ++n) {
      uint32_t c = n;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[n] = c;
    }
    return t;
  }();
  return table;
}

uint32_t Crc32(const std::string& bytes, size_t from) {
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = from; i < bytes.size(); ++i) c = CrcTable()[(c ^ static_cast<uint8_t>(bytes[i])) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

void PutU32(std::string* out, uint32_t v) {
  out->push_back(static_cast<char>(v >> 24));
  out->push_back(static_cast<char>(v >> 16));
  out->push_back(static_cast<char>(v >> 8));
  out->push_back(static_cast<char>(v));
}

uint32_t GetU32(const std::string& s, size_t at) {
  return (uint32_t(uint8_t(s[at])) << 24) | (uint32_t(uint8_t(s[at + 1])) << 16) |
         (uint32_t(uint8_t(s[at + 2])) << 8) | uint32_t(uint8_t(s[at + 3]));
}

void Chunk(std::string* png, const char type[4], const std::string& data) {
  PutU32(png, static_cast<uint32_t>(data.size()));
  const size_t start = png->size();
  png->append(type, 4);
  png->append(data);
  PutU32(png, Crc32(*png, start));
}

}  // namespace

Image::Image(int w, int h, uint8_t r, uint8_t g, uint8_t b) : width(w), height(h) {
  if (w < 0 || h < 0) throw std::invalid_argument("Image: negative size");
  rgb.resize(3 * static_cast<size_t>(w) * h);
  for (size_t i = 0; i < rgb.size(); i += 3) {
    rgb[i] = r;
    rgb[i + 1] = g;
    rgb[i + 2] = b;
  }
}

std::string EncodePng(const Image& image) {
  if (image.width <= 0 || image.height <= 0 || image.rgb.size() != 3 * size_t(image.width) * image.height) {
    throw std::invalid_argument("EncodePng: image of " + std::to_string(image.width) + " x " +
                                std::to_string(image.height) + " with " + std::to_string(image.rgb.size()) +
                                " bytes (needs width, height > 0 and 3 bytes per pixel)");
  }
  // Raw scanlines: filter byte 0 (None) then the row.
  const size_t row = 3 * size_t(image.width);
  std::string raw;
  raw.reserve((row + 1) * image.height);
  for (int y = 0; y < image.height; ++y) {
    raw.push_back('\0');
    raw.append(reinterpret_cast<const char*>(image.at(0, y)), row);
  }
  // zlib stream: header (deflate, 32K window, no dictionary, check bits), stored blocks, Adler-32.
  std::string z = {char(0x78), char(0x01)};
  for (size_t at = 0; at < raw.size() || at == 0; at += kMaxStoredBlock) {
    const size_t n = std::min(kMaxStoredBlock, raw.size() - at);
    const bool last = at + n >= raw.size();
    z.push_back(last ? 1 : 0);
    z.push_back(static_cast<char>(n & 0xFF));
    z.push_back(static_cast<char>(n >> 8));
    z.push_back(static_cast<char>(~n & 0xFF));
    z.push_back(static_cast<char>((~n >> 8) & 0xFF));
    z.append(raw, at, n);
    if (last) break;
  }
  uint32_t a = 1, b = 0;
  for (char ch : raw) {
    a = (a + static_cast<uint8_t>(ch)) % 65521;
    b = (b + a) % 65521;
  }
  PutU32(&z, (b << 16) | a);

  std::string png(reinterpret_cast<const char*>(kPngSignature), 8);
  std::string ihdr;
  PutU32(&ihdr, static_cast<uint32_t>(image.width));
  PutU32(&ihdr, static_cast<uint32_t>(image.height));
  ihdr += {char(8), char(2), char(0), char(0), char(0)};  // 8 bits, RGB, deflate, adaptive filters, no interlace
  Chunk(&png, "IHDR", ihdr);
  Chunk(&png, "IDAT", z);
  Chunk(&png, "IEND", "");
  return png;
}

void WritePng(const Image& image, const std::string& path) {
  const std::string bytes = EncodePng(image);
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (f == nullptr) throw std::runtime_error(path + ": cannot write (" + std::strerror(errno) + ")");
  const bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  const int closed = std::fclose(f);
  if (!ok || closed != 0) throw std::runtime_error(path + ": write error (" + std::strerror(errno) + ")");
}

Image ReadStoredPng(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::ostringstream s;
  s << in.rdbuf();
  const std::string png = s.str();
  auto bad = [&](const std::string& what) { return std::runtime_error(path + ": " + what); };
  if (png.size() < 8 || std::memcmp(png.data(), kPngSignature, 8) != 0) throw bad("not a PNG file");
  Image image;
  std::string z;
  for (size_t at = 8; at + 12 <= png.size();) {
    const uint32_t n = GetU32(png, at);
    if (at + 12 + size_t(n) > png.size()) throw bad("truncated chunk");
    const std::string type = png.substr(at + 4, 4);
    const std::string data = png.substr(at + 8, n);
    if (GetU32(png, at + 8 + n) != Crc32(png.substr(at + 4, 4 + n), 0)) throw bad("chunk " + type + ": bad CRC");
    if (type == "IHDR") {
      if (n != 13 || data[8] != 8 || data[9] != 2 || data[12] != 0) throw bad("only 8-bit RGB, not interlaced");
      image.width = static_cast<int>(GetU32(data, 0));
      image.height = static_cast<int>(GetU32(data, 4));
    } else if (type == "IDAT") {
      z += data;
    } else if (type == "IEND") {
      break;
    }
    at += 12 + n;
  }
  if (image.width <= 0 || image.height <= 0 || z.size() < 6) throw bad("no image data");
  std::string raw;
  for (size_t at = 2;;) {
    if (at + 5 > z.size()) throw bad("truncated deflate stream");
    const uint8_t header = static_cast<uint8_t>(z[at]);
    if ((header >> 1) != 0) throw bad("compressed deflate blocks are not supported (stored blocks only)");
    const size_t n = size_t(uint8_t(z[at + 1])) | (size_t(uint8_t(z[at + 2])) << 8);
    if (at + 5 + n > z.size()) throw bad("truncated deflate block");
    raw.append(z, at + 5, n);
    at += 5 + n;
    if (header & 1) break;
  }
  const size_t row = 3 * size_t(image.width);
  if (raw.size() != (row + 1) * image.height) throw bad("image data has the wrong size");
  image.rgb.resize(row * image.height);
  for (int y = 0; y < image.height; ++y) {
    if (raw[y * (row + 1)] != 0) throw bad("only filter type 0 is supported");
    std::memcpy(&image.rgb[y * row], &raw[y * (row + 1) + 1], row);
  }
  return image;
}

Image ContactSheet(const std::vector<Image>& frames, int columns, int gap, uint8_t background) {
  if (frames.empty() || columns < 1 || gap < 0) throw std::invalid_argument("ContactSheet: no frames or bad layout");
  const int w = frames[0].width, h = frames[0].height;
  const int cols = std::min<int>(columns, static_cast<int>(frames.size()));
  const int rows = (static_cast<int>(frames.size()) + cols - 1) / cols;
  Image sheet(gap + cols * (w + gap), gap + rows * (h + gap), background, background, background);
  for (size_t i = 0; i < frames.size(); ++i) {
    const Image& f = frames[i];
    const int x0 = gap + static_cast<int>(i % cols) * (w + gap);
    const int y0 = gap + static_cast<int>(i / cols) * (h + gap);
    for (int y = 0; y < std::min(h, f.height); ++y) {
      std::memcpy(sheet.at(x0, y0 + y), f.at(0, y), 3 * size_t(std::min(w, f.width)));
    }
  }
  return sheet;
}

}  // namespace shapeprobe::sim
