#include "engine/io/ply_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "engine/io/image_io.h"
#include "engine/io/byte_io.h"
#include "engine/io/ply_header.h"
#include "engine/raster/sh_basis.h"

namespace splatrel {

void writeGaussianPly(const std::string& path, const GaussianModel& m, int shDegree, const std::vector<PlyProperty>& extra) {
  for (const auto& e : extra)
    if (e.values.size() != m.count)
      throw std::invalid_argument("writeGaussianPly: property " + e.name + " has " + std::to_string(e.values.size()) + " values for " +
                                  std::to_string(m.count) + " Gaussians");
  const int K = (shDegree + 1) * (shDegree + 1);
  const int rest = 3 * K - 3;
  std::ostringstream h;
  h << "ply\nformat binary_little_endian 1.0\ncomment splatrel\nelement vertex " << m.count << "\n";
  for (const char* p : {"x", "y", "z", "nx", "ny", "nz", "f_dc_0", "f_dc_1", "f_dc_2"}) h << "property float " << p << "\n";
  for (int i = 0; i < rest; ++i) h << "property float f_rest_" << i << "\n";
  h << "property float opacity\n";
  for (int i = 0; i < 3; ++i) h << "property float scale_" << i << "\n";
  for (int i = 0; i < 4; ++i) h << "property float rot_" << i << "\n";
  for (uint32_t c = 0; c < m.featureChannels; ++c) h << "property float feat_" << c << "\n";
  for (const auto& e : extra) h << (e.integer ? "property int " : "property float ") << e.name << "\n";
  h << "end_header\n";
  std::string out = h.str();
  const size_t stride = 9 + rest + 1 + 3 + 4 + m.featureChannels + extra.size();
  std::vector<float> row(stride);
  out.reserve(out.size() + m.count * stride * 4);
  const auto& mean = m.group(ParamGroup::Means);
  const auto& sh = m.group(ParamGroup::ShCoeffs);
  const auto& ls = m.group(ParamGroup::LogScales);
  const auto& q = m.group(ParamGroup::Quats);
  const auto& op = m.group(ParamGroup::OpacityLogits);
  const auto& ft = m.group(ParamGroup::Features);
  for (size_t i = 0; i < m.count; ++i) {
    size_t o = 0;
    for (int k = 0; k < 3; ++k) row[o++] = mean[3 * i + k];
    for (int k = 0; k < 3; ++k) row[o++] = 0.0f;
    const float* s = &sh[i * GaussianModel::kShSlots * 3];
    for (int c = 0; c < 3; ++c) row[o++] = s[c];
    for (int c = 0; c < 3; ++c)  // channel-major: all R coefficients, then G, then B
      for (int k = 1; k < K; ++k) row[o++] = s[k * 3 + c];
    row[o++] = op[i];
    for (int k = 0; k < 3; ++k) row[o++] = ls[3 * i + k];
    for (int k = 0; k < 4; ++k) row[o++] = q[4 * i + k];
    for (uint32_t c = 0; c < m.featureChannels; ++c) row[o++] = ft[i * m.featureChannels + c];
    for (const auto& e : extra) {
      if (e.integer) {
        const int32_t v = int32_t(std::lround(e.values[i]));
        std::memcpy(&row[o++], &v, 4);
      } else {
        row[o++] = e.values[i];
      }
    }
    out.append(reinterpret_cast<const char*>(row.data()), stride * 4);
  }
  writeFileAtomic(path, out);
}

namespace {
constexpr float kOpacityLogitClamp = 20.0f;

// The other splat formats a user may bring, by their first bytes and name: which one it is and how to convert it.
void refuseOtherSplatFormats(const std::string& bytes, const std::string& path) {
  char head[4] = {0, 0, 0, 0};
  const size_t got = std::min<size_t>(4, bytes.size());
  std::memcpy(head, bytes.data(), got);
  if (got >= 3 && std::memcmp(head, "ply", 3) == 0) return;
  const std::string ext = [&] {
    const size_t dot = path.find_last_of('.');
    std::string e = dot == std::string::npos ? "" : path.substr(dot);
    for (char& c : e) c = char(std::tolower(static_cast<unsigned char>(c)));
    return e;
  }();
  std::string what;
  if (ext == ".spz" || (got >= 2 && uint8_t(head[0]) == 0x1f && uint8_t(head[1]) == 0x8b)) what = "a .spz file (Niantic's gzipped splats)";
  else if (ext == ".sog" || (got >= 4 && std::memcmp(head, "PK\x03\x04", 4) == 0)) what = "a .sog file (PlayCanvas' zipped WebP splats)";
  else if (ext == ".ksplat") what = "a .ksplat file (mkkellogg's GaussianSplats3D)";
  else if (ext == ".splat") what = "a .splat file (antimatter15's 32-byte rows: no SH, no header)";
  else return;  // readHeader names it "not a PLY file"
  throw std::runtime_error(path + ": " + what + ", not a 3DGS PLY; convert it first: npx @playcanvas/splat-transform " + path + " OUT.ply");
}

}  // namespace

GaussianModel readGaussianPly(const std::string& path, int* shDegree) {
  const std::string bytes = readFileBytes(path);
  refuseOtherSplatFormats(bytes, path);
  const ply::Header header = ply::readHeader(bytes, path, true);
  const ply::Element* vertex = header.find("vertex");
  static const std::vector<ply::Property> kNone;
  const std::vector<ply::Property>& props = vertex ? vertex->properties : kNone;  // none: refused as missing x below
  // SuperSplat / splat-transform's compressed PLY: quantized chunks, not 3DGS floats.
  bool packed = header.find("chunk") != nullptr;
  for (const auto& p : props) packed = packed || p.name.rfind("packed_", 0) == 0;
  if (packed)
    throw std::runtime_error(
        path +
        ": a compressed splat PLY ('chunk' element, packed_* properties, as SuperSplat and splat-transform "
        "write .compressed.ply); convert it to a standard 3DGS PLY first (npx @playcanvas/splat-transform IN.compressed.ply OUT.ply)");
  if (header.format != "binary_little_endian") throw std::runtime_error(path + ": only binary_little_endian PLY is supported");
  std::map<std::string, size_t> col;  // a property's byte offset in its row
  for (const auto& p : props) {
    if (p.bytes == 0)
      throw std::runtime_error(path + ": vertex property '" + p.name + "' has type '" + p.type + "' (not a fixed-size scalar)");
    col[p.name] = size_t(p.offset);
  }
  static const std::vector<std::string> kRequired = {"x",       "y",       "z",       "f_dc_0", "f_dc_1", "f_dc_2", "opacity",
                                                     "scale_0", "scale_1", "scale_2", "rot_0",  "rot_1",  "rot_2",  "rot_3"};
  auto required = [](const std::string& n) { return std::find(kRequired.begin(), kRequired.end(), n) != kRequired.end(); };
  // What is read must be float32; anything else (an int label, a uchar color) is skipped.
  for (const auto& p : props)
    if ((required(p.name) || p.name.rfind("f_rest_", 0) == 0 || p.name.rfind("feat_", 0) == 0) && p.type != "float" && p.type != "float32")
      throw std::runtime_error(path + ": property '" + p.name + "' is not float32");
  for (const std::string& need : kRequired)
    if (!col.count(need)) throw std::runtime_error(path + ": missing vertex property '" + need + "'");
  int rest = 0;
  while (col.count("f_rest_" + std::to_string(rest))) ++rest;
  int K = rest / 3 + 1;
  int deg = int(std::lround(std::sqrt(double(K)))) - 1;
  if ((deg + 1) * (deg + 1) != K || deg > 3)
    throw std::runtime_error(path + ": f_rest count " + std::to_string(rest) + " is not 3((d+1)^2-1) for d <= 3");
  uint32_t C = 0;
  while (col.count("feat_" + std::to_string(C))) ++C;
  // The vertex count against the bytes there are, before anything is allocated for it.
  const uint64_t body = header.dataOffset + header.offsetOf(*vertex, path);
  const size_t available = header.streamSize > body ? size_t(header.streamSize - body) : 0;
  const size_t count = vertex->count;
  const size_t rowBytes = size_t(vertex->rowBytes());
  if (count > available / rowBytes)
    throw std::runtime_error(path + ": 'element vertex " + std::to_string(count) + "' needs " + std::to_string(count) + " x " +
                             std::to_string(rowBytes) + " bytes, the file has " + std::to_string(available) + " after its header");
  GaussianModel m;
  m.featureChannels = C;
  m.resize(count);
  ByteReader in(bytes, path, size_t(body));
  for (size_t i = 0; i < count; ++i) {
    const char* row = in.view(rowBytes, "vertex " + std::to_string(i) + " of " + std::to_string(count));
    auto v = [&](const std::string& n) {
      float x;
      std::memcpy(&x, row + col[n], 4);
      return x;
    };
    for (int k = 0; k < 3; ++k) m.group(ParamGroup::Means)[3 * i + k] = v(std::string(1, "xyz"[k]));
    float* s = &m.group(ParamGroup::ShCoeffs)[i * GaussianModel::kShSlots * 3];
    for (int c = 0; c < 3; ++c) s[c] = v("f_dc_" + std::to_string(c));
    for (int c = 0; c < 3; ++c)
      for (int k = 1; k < K; ++k) s[k * 3 + c] = v("f_rest_" + std::to_string(c * (K - 1) + k - 1));
    // splat-transform writes +inf for fully opaque splats (and -inf for invisible ones): clamped to a logit whose
    // sigmoid is 1 (or 0) in float, so the model stays finite and trainable. NaN is still refused below.
    const float logit = v("opacity");
    m.group(ParamGroup::OpacityLogits)[i] = std::isinf(logit) ? std::copysign(kOpacityLogitClamp, logit) : logit;
    for (int k = 0; k < 3; ++k) m.group(ParamGroup::LogScales)[3 * i + k] = v("scale_" + std::to_string(k));
    for (int k = 0; k < 4; ++k) m.group(ParamGroup::Quats)[4 * i + k] = v("rot_" + std::to_string(k));
    for (uint32_t c = 0; c < C; ++c) m.group(ParamGroup::Features)[i * C + c] = v("feat_" + std::to_string(c));
  }
  if (shDegree) *shDegree = deg;
  m.checkFinite(path);
  return m;
}

void writeSplatFile(const std::string& path, const GaussianModel& m) {
  std::vector<size_t> order(m.count);
  std::iota(order.begin(), order.end(), 0);
  const auto& ls = m.group(ParamGroup::LogScales);
  const auto& op = m.group(ParamGroup::OpacityLogits);
  auto importance = [&](size_t i) { return std::exp(ls[3 * i] + ls[3 * i + 1] + ls[3 * i + 2]) / (1 + std::exp(-op[i])); };
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return importance(a) > importance(b); });
  std::string out(m.count * 32, '\0');
  for (size_t r = 0; r < m.count; ++r) {
    size_t i = order[r];
    char* p = &out[r * 32];
    float pos[3], sc[3];
    for (int k = 0; k < 3; ++k) {
      pos[k] = m.group(ParamGroup::Means)[3 * i + k];
      sc[k] = std::exp(ls[3 * i + k]);
    }
    std::memcpy(p, pos, 12);
    std::memcpy(p + 12, sc, 12);
    const float* s = &m.group(ParamGroup::ShCoeffs)[i * GaussianModel::kShSlots * 3];
    for (int c = 0; c < 3; ++c) p[24 + c] = char(uint8_t(std::clamp((0.5 + ShConstants::C0 * s[c]) * 255.0, 0.0, 255.0)));
    p[27] = char(uint8_t(std::clamp(255.0 / (1 + std::exp(-op[i])), 0.0, 255.0)));
    const float* q = &m.group(ParamGroup::Quats)[4 * i];
    double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (int k = 0; k < 4; ++k) p[28 + k] = char(uint8_t(std::clamp(q[k] / n * 128.0 + 128.0, 0.0, 255.0)));
  }
  writeFileAtomic(path, out);
}

}  // namespace splatrel
