#pragma once
// Images in and out (OpenImageIO): float RGB(A) images, 8- and 16-bit PNGs, 16-bit id maps, downscaling, atomic
// writes.
#include <cstdint>
#include <string>
#include <vector>

namespace splatrel {

// A float image, channel-interleaved, values in [0, 1] for color.
struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<float> pixels;
  float& at(int x, int y, int c) { return pixels[(size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c) const { return pixels[(size_t(y) * width + x) * channels + c]; }
};

// Reads any image OpenImageIO reads; throws naming the file when it cannot.
Image loadImage(const std::string& path);
// Writes an 8-bit PNG (or 16-bit when sixteenBit) through a temporary file and a rename.
void savePng(const std::string& path, const Image& img, bool sixteenBit = false);
// Writes a 16-bit PNG of raw integer values (instance ids, depth in fixed point). Atomic.
void savePng16(const std::string& path, int width, int height, int channels, const std::vector<uint16_t>& values);
// Reads a 16-bit PNG's raw integer values (channel-interleaved).
std::vector<uint16_t> loadPng16(const std::string& path, int* width, int* height, int* channels);
// Box-filter downscale by an integer factor (partial edge blocks average what they cover).
Image downscale(const Image& img, int factor);
// RGB over a background color: RGBA -> RGB with alpha compositing; RGB is returned as is; gray is expanded.
Image compositeRgb(const Image& img, const float background[3]);
// The bytes of a file; throws "PATH: cannot open" when it cannot be read.
std::string readFileBytes(const std::string& path);
// Writes `bytes` to `path` atomically (temporary file in the same folder, then rename).
void writeFileAtomic(const std::string& path, const std::string& bytes);

}  // namespace splatrel
