#include "engine/io/ply_header.h"

#include <sstream>
#include <stdexcept>

namespace splatrel::ply {

int scalarBytes(const std::string& type) {
  if (type == "char" || type == "uchar" || type == "int8" || type == "uint8") return 1;
  if (type == "short" || type == "ushort" || type == "int16" || type == "uint16") return 2;
  if (type == "int" || type == "uint" || type == "float" || type == "int32" || type == "uint32" || type == "float32") return 4;
  if (type == "double" || type == "float64") return 8;
  return 0;
}

bool Element::fixedSize() const {
  for (const auto& p : properties)
    if (p.bytes == 0) return false;
  return true;
}

uint64_t Element::rowBytes() const {
  uint64_t n = 0;
  for (const auto& p : properties) n += uint64_t(p.bytes);
  return n;
}

const Element* Header::find(const std::string& name) const {
  for (const auto& e : elements)
    if (e.name == name) return &e;
  return nullptr;
}

uint64_t Header::offsetOf(const Element& e, const std::string& path) const {
  uint64_t off = 0;
  const uint64_t available = streamSize > dataOffset ? streamSize - dataOffset : 0;
  for (const auto& before : elements) {
    if (&before == &e) break;
    if (before.count == 0) continue;
    if (!before.fixedSize())
      throw std::runtime_error(path + ": element '" + before.name + "' before '" + e.name +
                               "' has a list or an unknown property type (its length is not in the header)");
    const uint64_t row = before.rowBytes();
    if (row && before.count > (available - off) / row)
      throw std::runtime_error(path + ": element '" + before.name + "' claims " + std::to_string(before.count) +
                               " rows, more than the file holds");
    off += before.count * row;
  }
  return off;
}

Header readHeader(const std::string& bytes, const std::string& path, bool requireMagic) {
  Header h;
  size_t at = 0;
  // The next line (getline's: up to '\n', which is dropped; the last one may lack it); false at the end.
  auto nextLine = [&](std::string& line) {
    if (at >= bytes.size()) return false;
    const size_t nl = bytes.find('\n', at);
    const size_t end = nl == std::string::npos ? bytes.size() : nl;
    line.assign(bytes, at, end - at);
    at = nl == std::string::npos ? bytes.size() : nl + 1;
    return true;
  };
  std::string line;
  if (requireMagic && (!nextLine(line) || line != "ply")) throw std::runtime_error(path + ": not a PLY file");
  while (nextLine(line)) {
    if (line == "end_header") {
      h.complete = true;
      break;
    }
    std::istringstream s(line);
    std::string w;
    s >> w;
    if (w == "format") {
      s >> h.format;
    } else if (w == "element") {
      Element e;
      s >> e.name >> e.count;  // not a number: 0 (and a negative one wraps, to be refused by the bound checks)
      h.elements.push_back(std::move(e));
    } else if (w == "property") {
      Property p;
      s >> p.type;
      if (p.type == "list") s >> p.countType >> p.itemType;
      s >> p.name;
      if (h.elements.empty()) h.elements.emplace_back();  // a property before any element: one with no name and no rows
      Element& e = h.elements.back();
      p.bytes = p.type == "list" ? 0 : scalarBytes(p.type);
      if (!e.properties.empty()) p.offset = e.properties.back().offset + uint64_t(e.properties.back().bytes);
      e.properties.push_back(std::move(p));
    }
  }
  h.streamSize = bytes.size();
  h.dataOffset = h.complete ? at : h.streamSize;
  return h;
}

}  // namespace splatrel::ply
