#include "engine/io/image_io.h"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <sstream>
#include <unistd.h>

namespace splatrel {

namespace {
// Before OpenImageIO opens it: a regular file (on a directory or a device it would try every format, and libheif then
// allocates 1 GiB for a folder), named without a NUL character.
void checkImageFile(const std::string& path) {
  if (path.find('\0') != std::string::npos) throw std::runtime_error(path.c_str() + std::string(": an image path with a NUL character"));
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": image file not found");
  if (!std::filesystem::is_regular_file(path)) throw std::runtime_error(path + ": not a regular file");
}
// Sizes a header may claim: at most 32768 pixels a side and 2^28 values, before anything is allocated for them.
void checkImageSize(const std::string& path, const OIIO::ImageSpec& spec) {
  if (spec.width <= 0 || spec.height <= 0 || spec.nchannels <= 0 || spec.width > 32768 || spec.height > 32768 || spec.nchannels > 16 ||
      size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels) > (size_t(1) << 28))
    throw std::runtime_error(path + ": implausible image size " + std::to_string(spec.width) + "x" + std::to_string(spec.height) + "x" +
                             std::to_string(spec.nchannels));
}
}  // namespace

Image loadImage(const std::string& path) {
  checkImageFile(path);
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw std::runtime_error(path + ": cannot read image (" + OIIO::geterror() + ")");
  const OIIO::ImageSpec& spec = in->spec();
  checkImageSize(path, spec);
  Image img;
  img.width = spec.width;
  img.height = spec.height;
  img.channels = spec.nchannels;
  img.pixels.resize(size_t(img.width) * img.height * img.channels);
  if (!in->read_image(0, 0, 0, img.channels, OIIO::TypeDesc::FLOAT, img.pixels.data()))
    throw std::runtime_error(path + ": cannot decode image (" + in->geterror() + ")");
  in->close();
  return img;
}

std::string readFileBytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path + ": cannot open");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

void writeFileAtomic(const std::string& path, const std::string& bytes) {
  std::string tmp = path + ".tmp" + std::to_string(getpid());
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) throw std::runtime_error(path + ": cannot write (" + std::strerror(errno) + ")");
    f.write(bytes.data(), std::streamsize(bytes.size()));
    if (!f) throw std::runtime_error(path + ": write failed");
  }
  std::filesystem::rename(tmp, path);
}

void savePng(const std::string& path, const Image& img, bool sixteenBit) {
  std::string tmp = path + ".tmp" + std::to_string(getpid()) + ".png";
  auto out = OIIO::ImageOutput::create(tmp);
  if (!out) throw std::runtime_error(path + ": cannot create PNG writer");
  OIIO::ImageSpec spec(img.width, img.height, img.channels, sixteenBit ? OIIO::TypeDesc::UINT16 : OIIO::TypeDesc::UINT8);
  if (!out->open(tmp, spec)) throw std::runtime_error(path + ": cannot open for writing (" + out->geterror() + ")");
  std::vector<float> clamped(img.pixels.size());
  for (size_t i = 0; i < clamped.size(); ++i) clamped[i] = std::clamp(img.pixels[i], 0.0f, 1.0f);
  if (!out->write_image(OIIO::TypeDesc::FLOAT, clamped.data()))
    throw std::runtime_error(path + ": PNG write failed (" + out->geterror() + ")");
  out->close();
  std::filesystem::rename(tmp, path);
}

void savePng16(const std::string& path, int w, int h, int channels, const std::vector<uint16_t>& values) {
  if (values.size() != size_t(w) * h * channels) throw std::runtime_error(path + ": 16-bit image data has the wrong size");
  std::string tmp = path + ".tmp" + std::to_string(getpid()) + ".png";
  auto out = OIIO::ImageOutput::create(tmp);
  if (!out) throw std::runtime_error(path + ": cannot create PNG writer");
  OIIO::ImageSpec spec(w, h, channels, OIIO::TypeDesc::UINT16);
  if (!out->open(tmp, spec) || !out->write_image(OIIO::TypeDesc::UINT16, values.data()))
    throw std::runtime_error(path + ": PNG write failed (" + out->geterror() + ")");
  out->close();
  std::filesystem::rename(tmp, path);
}

std::vector<uint16_t> loadPng16(const std::string& path, int* w, int* h, int* c) {
  checkImageFile(path);
  auto in = OIIO::ImageInput::open(path);
  if (!in) throw std::runtime_error(path + ": cannot read image (" + OIIO::geterror() + ")");
  const auto& spec = in->spec();
  checkImageSize(path, spec);
  std::vector<uint16_t> v(size_t(spec.width) * spec.height * spec.nchannels);
  if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT16, v.data())) throw std::runtime_error(path + ": cannot decode image");
  *w = spec.width;
  *h = spec.height;
  *c = spec.nchannels;
  return v;
}

Image downscale(const Image& img, int f) {
  if (f <= 1) return img;
  Image o;
  o.width = (img.width + f - 1) / f;
  o.height = (img.height + f - 1) / f;
  o.channels = img.channels;
  o.pixels.assign(size_t(o.width) * o.height * o.channels, 0.0f);
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x) {
      int n = 0;
      std::vector<double> acc(o.channels, 0.0);
      for (int yy = y * f; yy < std::min(img.height, (y + 1) * f); ++yy)
        for (int xx = x * f; xx < std::min(img.width, (x + 1) * f); ++xx, ++n)
          for (int c = 0; c < o.channels; ++c) acc[c] += img.at(xx, yy, c);
      for (int c = 0; c < o.channels; ++c) o.at(x, y, c) = float(acc[c] / n);
    }
  return o;
}

Image compositeRgb(const Image& img, const float bg[3]) {
  Image o;
  o.width = img.width;
  o.height = img.height;
  o.channels = 3;
  o.pixels.resize(size_t(o.width) * o.height * 3);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      float a = img.channels == 4 || img.channels == 2 ? img.at(x, y, img.channels - 1) : 1.0f;
      for (int c = 0; c < 3; ++c) {
        float v = img.channels >= 3 ? img.at(x, y, c) : img.at(x, y, 0);
        o.at(x, y, c) = v * a + bg[c] * (1.0f - a);
      }
    }
  return o;
}

}  // namespace splatrel
