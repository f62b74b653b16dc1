#pragma once
// The header of a PLY file (Turk's format, as 3DGS, nerfstudio and COLMAP write it): its format, its elements in
// order with their counts and properties, and where the data starts. One reader for both PLY readers, the Gaussian
// splat (engine/io/ply_io.h) and the nerfstudio point cloud (readPointCloudPly in engine/io/dataset.h); what each
// accepts (formats, property types, the elements it reads) is theirs to check.
#include <cstdint>
#include <string>
#include <vector>

namespace splatrel::ply {

// Bytes of a scalar property type (char uchar short ushort int uint float double and int8 uint8 int16 uint16 int32
// uint32 float32 float64); 0 for anything else.
int scalarBytes(const std::string& type);

struct Property {
  std::string name;
  std::string type;                 // the scalar type as written, or "list" (countType, itemType below)
  std::string countType, itemType;  // a list's
  int bytes = 0;                    // the scalar's size; 0 for a list or an unknown type
  uint64_t offset = 0;              // bytes before it in its element's row (meaningful while every property before it has a size)
};

struct Element {
  std::string name;
  uint64_t count = 0;  // as written ("element NAME N"; not a number: 0); not checked against the file
  std::vector<Property> properties;
  // Every property is a known scalar: each row is rowBytes() long.
  bool fixedSize() const;
  uint64_t rowBytes() const;
};

struct Header {
  bool complete = false;  // an "end_header" line ends it
  std::string format;     // "binary_little_endian", "ascii", ... (the last "format" line; empty without one)
  std::vector<Element> elements;
  uint64_t dataOffset = 0;  // the bytes before the data: past "end_header", or the file's end without it
  uint64_t streamSize = 0;  // the file's length in bytes
  // The first element named `name`, or null.
  const Element* find(const std::string& name) const;
  // The bytes after the data start that the elements before `e` take. Throws std::runtime_error naming `path` when
  // one of them with rows has a list or an unknown type (its length is not in the header) or claims more than the
  // file holds.
  uint64_t offsetOf(const Element& e, const std::string& path) const;
};

// Reads the header at the start of a file's bytes: every line up to "end_header" (exactly; the whole file without
// one). Lines of other keywords (comment, obj_info, ply) are skipped; properties before any element line make an
// element of their own, with no name and no rows. The body is then read with a ByteReader from dataOffset. Throws
// std::runtime_error naming `path` when `requireMagic` and the first line is not "ply".
Header readHeader(const std::string& bytes, const std::string& path, bool requireMagic);

}  // namespace splatrel::ply
