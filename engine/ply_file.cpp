#include "engine/ply_file.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "engine/mesh.h"

namespace posefree {
namespace {

namespace fs = std::filesystem;

// --- Header --------------------------------------------------------------------------------------

enum class Type { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

struct TypeInfo {
  Type type;
  int bytes;
  bool integer;
  double max;  // colour normalisation: integer colours are divided by their type's maximum
};

std::optional<TypeInfo> type_named(const std::string& name) {
  static const std::map<std::string, TypeInfo> types = {
      {"char", {Type::Int8, 1, true, 127}},           {"int8", {Type::Int8, 1, true, 127}},
      {"uchar", {Type::UInt8, 1, true, 255}},         {"uint8", {Type::UInt8, 1, true, 255}},
      {"short", {Type::Int16, 2, true, 32767}},       {"int16", {Type::Int16, 2, true, 32767}},
      {"ushort", {Type::UInt16, 2, true, 65535}},     {"uint16", {Type::UInt16, 2, true, 65535}},
      {"int", {Type::Int32, 4, true, 2147483647.0}},  {"int32", {Type::Int32, 4, true, 2147483647.0}},
      {"uint", {Type::UInt32, 4, true, 4294967295.0}}, {"uint32", {Type::UInt32, 4, true, 4294967295.0}},
      {"float", {Type::Float32, 4, false, 1}},        {"float32", {Type::Float32, 4, false, 1}},
      {"double", {Type::Float64, 8, false, 1}},       {"float64", {Type::Float64, 8, false, 1}}};
  const auto it = types.find(name);
  if (it == types.end()) return std::nullopt;
  return it->second;
}

double type_min(Type t) {
  switch (t) {
    case Type::Int8: return -128;
    case Type::Int16: return -32768;
    case Type::Int32: return -2147483648.0;
    case Type::UInt8: case Type::UInt16: case Type::UInt32: return 0;
    default: return -std::numeric_limits<double>::infinity();
  }
}

struct Property {
  std::string name;
  TypeInfo value;
  std::optional<TypeInfo> list_count;  // set for `property list COUNT_TYPE TYPE NAME`
};

struct Element {
  std::string name;
  uint64_t count = 0;
  std::vector<Property> properties;
  int header_line = 0;
};

enum class Format { Ascii, BinaryLittleEndian, BinaryBigEndian };

struct Header {
  Format format = Format::Ascii;
  std::vector<Element> elements;
  std::string texture_file;
  size_t body_offset = 0;
};

// Parses and checks the header, and the element counts against the bytes after it (a count the
// file cannot hold is refused before anything is allocated for it).
Header read_header(const std::string& bytes, const fs::path& path) {
  const auto fail = [&](int line, const std::string& what) {
    throw MeshError(fmt::format("mesh file {}: PLY header line {}: {}", path.string(), line, what));
  };
  Header h;
  bool have_format = false;
  size_t pos = 0;
  for (int number = 1;; ++number) {
    if (pos >= bytes.size()) fail(number, "the file ends before end_header");
    if (pos > (1u << 20)) fail(number, "no end_header in the first MiB");
    const size_t eol = bytes.find('\n', pos);
    std::string text = bytes.substr(pos, eol == std::string::npos ? std::string::npos : eol - pos);
    pos = eol == std::string::npos ? bytes.size() : eol + 1;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    std::istringstream words(text);
    std::string keyword;
    words >> keyword;
    std::vector<std::string> rest;
    for (std::string w; words >> w;) rest.push_back(w);
    if (number == 1) {
      if (keyword != "ply" || !rest.empty()) fail(1, "expected 'ply' (not a PLY file)");
    } else if (keyword == "comment" || keyword == "obj_info") {
      if (keyword == "comment" && rest.size() >= 2 && rest[0] == "TextureFile") {
        const size_t name = text.find_first_not_of(" \t", text.find("TextureFile") + 11);
        h.texture_file = text.substr(name);
      }
    } else if (keyword == "format") {
      if (rest.size() != 2 || (rest[0] != "ascii" && rest[0] != "binary_little_endian" &&
                               rest[0] != "binary_big_endian"))
        fail(number, "expected 'format ascii|binary_little_endian|binary_big_endian VERSION'");
      h.format = rest[0] == "ascii"                  ? Format::Ascii
                 : rest[0] == "binary_little_endian" ? Format::BinaryLittleEndian
                                                     : Format::BinaryBigEndian;
      have_format = true;
    } else if (keyword == "element") {
      uint64_t count = 0;
      const auto [end, ec] =
          rest.size() == 2 ? std::from_chars(rest[1].data(), rest[1].data() + rest[1].size(), count)
                           : std::from_chars_result{nullptr, std::errc::invalid_argument};
      if (ec != std::errc() || end != rest[1].data() + rest[1].size())
        fail(number, "expected 'element NAME COUNT' with a non-negative integer COUNT");
      // A second vertex or face element would leave attributes of different lengths (found by
      // fuzzing); no exporter writes one.
      for (const Element& e : h.elements)
        if (e.name == rest[0] && (e.name == "vertex" || e.name == "face"))
          fail(number, fmt::format("a second '{}' element (the first is on line {})", e.name, e.header_line));
      h.elements.push_back({.name = rest[0], .count = count, .header_line = number});
    } else if (keyword == "property") {
      if (h.elements.empty()) fail(number, "a property before any element");
      const auto count_type = rest.size() == 4 ? type_named(rest[1]) : std::nullopt;
      const auto list_type = rest.size() == 4 ? type_named(rest[2]) : std::nullopt;
      const auto scalar_type = rest.size() == 2 ? type_named(rest[0]) : std::nullopt;
      if (rest.size() == 4 && rest[0] == "list" && count_type && list_type && count_type->integer) {
        h.elements.back().properties.push_back({rest[3], *list_type, count_type});
      } else if (scalar_type) {
        h.elements.back().properties.push_back({rest[1], *scalar_type, std::nullopt});
      } else {
        fail(number, "expected 'property TYPE NAME' or 'property list COUNT_TYPE TYPE NAME' with PLY "
                     "types (char, uchar, short, ushort, int, uint, float, double or their sized "
                     "names; an integer COUNT_TYPE)");
      }
    } else if (keyword == "end_header") {
      if (!have_format) fail(number, "end_header before a format line");
      break;
    } else {
      fail(number, fmt::format("unknown keyword '{}' (expected element, property, comment, "
                               "obj_info, format or end_header)",
                               keyword.substr(0, 40)));
    }
  }
  h.body_offset = pos;

  // The smallest body the counts need: binary rows of their fixed sizes; ASCII rows of at least
  // one character and one separator per property.
  const uint64_t body = bytes.size() - pos;
  for (const Element& e : h.elements) {
    uint64_t row = 0;
    for (const Property& p : e.properties)
      row += h.format == Format::Ascii ? 2 : uint64_t(p.list_count ? p.list_count->bytes : p.value.bytes);
    if (e.count > 0 && row == 0)
      fail(e.header_line, fmt::format("element '{}' has {} rows but no properties", e.name, e.count));
    if (e.count > body / std::max<uint64_t>(row, 1))
      throw MeshError(fmt::format(
          "mesh file {}: its PLY header declares {} rows of an element, more than the {} bytes "
          "after the header can hold (a truncated or corrupt file)",
          path.string(), e.count, body));
  }
  return h;
}

// --- Body ----------------------------------------------------------------------------------------

// Reads the body's values one at a time, in either encoding; errors say where.
class BodyReader {
 public:
  BodyReader(const std::string& bytes, const Header& h, const fs::path& path)
      : bytes_(bytes), pos_(h.body_offset), format_(h.format), path_(path) {
    // ASCII lines count from the header's first line.
    line_ = 1 + int(std::count(bytes.begin(), bytes.begin() + long(h.body_offset), '\n'));
  }

  // Where errors are: set before each property.
  void at(const Element& e, uint64_t row, const Property& p) {
    element_ = &e;
    row_ = row;
    property_ = &p;
  }

  double value(const TypeInfo& t) {
    return format_ == Format::Ascii ? ascii_value(t) : binary_value(t);
  }

  size_t bytes_left() const { return bytes_.size() - pos_; }

  [[noreturn]] void fail(const std::string& what) const {
    const std::string where = format_ == Format::Ascii ? fmt::format("line {}", line_)
                                                       : fmt::format("byte {}", pos_);
    throw MeshError(fmt::format("mesh file {}: {} ({} {}, property '{}'): {}", path_.string(),
                                where, element_->name, row_, property_->name, what));
  }

 private:
  double ascii_value(const TypeInfo& t) {
    while (pos_ < bytes_.size() && std::isspace(static_cast<unsigned char>(bytes_[pos_]))) {
      if (bytes_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= bytes_.size()) fail("the file ends inside this row");
    size_t end = pos_;
    while (end < bytes_.size() && !std::isspace(static_cast<unsigned char>(bytes_[end]))) ++end;
    const char* first = bytes_.data() + pos_;
    const char* last = bytes_.data() + end;
    const std::string token(first, std::min<size_t>(last - first, 40));
    if (last - first > 1 && *first == '+') ++first;  // from_chars takes no plus sign
    double v = 0;
    if (t.integer) {
      int64_t i = 0;
      const auto [p, ec] = std::from_chars(first, last, i);
      if (ec != std::errc() || p != last)
        fail(fmt::format("expected an integer, got '{}'", token));
      v = double(i);
      if (v < type_min(t.type) || v > t.max)
        fail(fmt::format("{} is out of range for its type", token));
    } else {
      const auto [p, ec] = std::from_chars(first, last, v);
      if (ec != std::errc() || p != last) fail(fmt::format("expected a number, got '{}'", token));
      if (t.type == Type::Float32) v = double(float(v));  // as a binary file would hold it
    }
    pos_ = end;
    return v;
  }

  double binary_value(const TypeInfo& t) {
    if (bytes_left() < size_t(t.bytes)) fail("the file ends inside this row");
    unsigned char raw[8];
    std::memcpy(raw, bytes_.data() + pos_, size_t(t.bytes));
    pos_ += size_t(t.bytes);
    const bool swap = (format_ == Format::BinaryBigEndian) == (std::endian::native == std::endian::little);
    if (swap) std::reverse(raw, raw + t.bytes);
    auto as = [&raw](auto v) {
      std::memcpy(&v, raw, sizeof v);
      return double(v);
    };
    switch (t.type) {
      case Type::Int8: return as(int8_t{});
      case Type::UInt8: return as(uint8_t{});
      case Type::Int16: return as(int16_t{});
      case Type::UInt16: return as(uint16_t{});
      case Type::Int32: return as(int32_t{});
      case Type::UInt32: return as(uint32_t{});
      case Type::Float32: return as(float{});
      case Type::Float64: return as(double{});
    }
    return 0;
  }

  const std::string& bytes_;
  size_t pos_;
  Format format_;
  const fs::path& path_;
  int line_ = 1;
  const Element* element_ = nullptr;
  uint64_t row_ = 0;
  const Property* property_ = nullptr;
};

// Reads past one list; each entry takes at least a byte, so a longer count is a corrupt file.
double list_length(BodyReader& in, const Property& p) {
  const double n = in.value(*p.list_count);
  if (n < 0) in.fail(fmt::format("a list cannot have {} entries", n));
  if (n > double(in.bytes_left()))
    in.fail(fmt::format("a list of {} entries does not fit in the {} bytes left", n, in.bytes_left()));
  return n;
}

void skip_list(BodyReader& in, const Property& p) {
  const double n = list_length(in, p);
  for (double i = 0; i < n; ++i) in.value(p.value);
}

// Where a vertex property goes; the names are those assimp reads, so files load as they did.
enum class Slot { None, X, Y, Z, NX, NY, NZ, Red, Green, Blue, U, V };

Slot vertex_slot(const std::string& name) {
  static const std::map<std::string, Slot> slots = {
      {"x", Slot::X},           {"y", Slot::Y},          {"z", Slot::Z},
      {"nx", Slot::NX},         {"ny", Slot::NY},        {"nz", Slot::NZ},
      {"normal_x", Slot::NX},   {"normal_y", Slot::NY},  {"normal_z", Slot::NZ},
      {"red", Slot::Red},       {"green", Slot::Green},  {"blue", Slot::Blue},
      {"r", Slot::Red},         {"g", Slot::Green},      {"b", Slot::Blue},
      {"diffuse_red", Slot::Red}, {"diffuse_green", Slot::Green}, {"diffuse_blue", Slot::Blue},
      {"texture_u", Slot::U},   {"texture_v", Slot::V},  {"u", Slot::U},
      {"v", Slot::V},           {"s", Slot::U},          {"t", Slot::V},
      {"texture_s", Slot::U},   {"texture_t", Slot::V},  {"tx", Slot::U},
      {"ty", Slot::V}};
  const auto it = slots.find(name);
  return it == slots.end() ? Slot::None : it->second;
}

bool is_face_indices(const Property& p) {
  return p.list_count && (p.name == "vertex_indices" || p.name == "vertex_index");
}

void read_vertices(BodyReader& in, const Element& e, const fs::path& path, PlyContents& out) {
  std::vector<Slot> slots;
  bool has[12] = {};
  for (const Property& p : e.properties) {
    slots.push_back(p.list_count ? Slot::None : vertex_slot(p.name));
    has[int(slots.back())] = true;
  }
  if (!has[int(Slot::X)] || !has[int(Slot::Y)] || !has[int(Slot::Z)])
    throw MeshError(fmt::format("mesh file {}: PLY element 'vertex' has no x, y and z properties",
                                path.string()));
  const bool normals = has[int(Slot::NX)] && has[int(Slot::NY)] && has[int(Slot::NZ)];
  const bool colors = has[int(Slot::Red)] && has[int(Slot::Green)] && has[int(Slot::Blue)];
  const bool texcoords = has[int(Slot::U)] && has[int(Slot::V)];
  out.positions.resize(e.count);
  if (normals) out.normals.resize(e.count);
  if (colors) out.colors.resize(e.count);
  if (texcoords) out.texcoords.resize(e.count);
  for (uint64_t row = 0; row < e.count; ++row) {
    for (size_t k = 0; k < e.properties.size(); ++k) {
      const Property& p = e.properties[k];
      in.at(e, row, p);
      if (p.list_count) {  // a list in the vertex element: read past it
        skip_list(in, p);
        continue;
      }
      const double v = in.value(p.value);
      const float colour = float(p.value.integer ? v / p.value.max : v);
      switch (slots[k]) {
        case Slot::X: out.positions[row].x = float(v); break;
        case Slot::Y: out.positions[row].y = float(v); break;
        case Slot::Z: out.positions[row].z = float(v); break;
        case Slot::NX: if (normals) out.normals[row].x = float(v); break;
        case Slot::NY: if (normals) out.normals[row].y = float(v); break;
        case Slot::NZ: if (normals) out.normals[row].z = float(v); break;
        case Slot::Red: if (colors) out.colors[row].r = colour; break;
        case Slot::Green: if (colors) out.colors[row].g = colour; break;
        case Slot::Blue: if (colors) out.colors[row].b = colour; break;
        case Slot::U: if (texcoords) out.texcoords[row].x = float(v); break;
        case Slot::V: if (texcoords) out.texcoords[row].y = float(v); break;
        case Slot::None: break;
      }
    }
  }
}

// Splits a polygon into triangles: a quad along the diagonal that lies inside it (a concave quad
// has one), any other polygon as a fan from its first corner (right for convex ones; BOP models
// hold triangles only). Points and lines have no area to draw and are dropped.
void append_polygon(const std::vector<uint32_t>& polygon, PlyContents& out) {
  if (polygon.size() == 4 && !out.positions.empty()) {
    const auto at = [&](int k) { return glm::dvec3(out.positions[polygon[size_t(k)]]); };
    const glm::dvec3 diagonal = at(2) - at(0);
    // Corners 1 and 3 on the same side of the diagonal 0-2: it runs outside; take 1-3.
    const bool outside =
        glm::dot(glm::cross(diagonal, at(1) - at(0)), glm::cross(diagonal, at(3) - at(0))) > 0;
    const int s = outside ? 1 : 0;
    out.triangles.insert(out.triangles.end(),
                         {polygon[size_t(s)], polygon[size_t(s + 1)], polygon[size_t(s + 2)]});
    out.triangles.insert(out.triangles.end(),
                         {polygon[size_t(s)], polygon[size_t(s + 2)], polygon[size_t((s + 3) % 4)]});
    return;
  }
  for (size_t k = 2; k < polygon.size(); ++k)
    out.triangles.insert(out.triangles.end(), {polygon[0], polygon[k - 1], polygon[k]});
}

void read_faces(BodyReader& in, const Element& e, uint64_t vertex_count, const fs::path& path,
                PlyContents& out) {
  std::vector<uint32_t> polygon;
  bool warned = false;
  for (uint64_t row = 0; row < e.count; ++row) {
    for (const Property& p : e.properties) {
      in.at(e, row, p);
      if (!p.list_count) {
        in.value(p.value);
        continue;
      }
      const double n = list_length(in, p);
      const bool indices = is_face_indices(p);
      if (!indices && !warned && p.name == "texcoord") {
        spdlog::warn("mesh file {}: per-face texture coordinates ('texcoord') are not read; give "
                     "them per vertex (texture_u, texture_v)", path.string());
        warned = true;
      }
      polygon.clear();
      for (double i = 0; i < n; ++i) {
        const double v = in.value(p.value);
        if (!indices) continue;
        if (!(v >= 0 && v < double(vertex_count) && v == std::floor(v)))
          in.fail(fmt::format("vertex index {} is not one of the {} vertices", v, vertex_count));
        polygon.push_back(uint32_t(v));
      }
      append_polygon(polygon, out);
    }
  }
}

}  // namespace

PlyContents read_ply(const fs::path& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw MeshError(fmt::format("cannot open mesh file {}", path.string()));
  const std::string bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  if (file.bad()) throw MeshError(fmt::format("cannot read mesh file {}", path.string()));
  const Header h = read_header(bytes, path);

  uint64_t vertex_count = 0;
  bool have_vertices = false;
  for (const Element& e : h.elements)
    if (e.name == "vertex") vertex_count = e.count, have_vertices = true;
  if (!have_vertices)
    throw MeshError(fmt::format("mesh file {}: PLY header has no 'element vertex'", path.string()));

  PlyContents out;
  out.texture_file = h.texture_file;
  BodyReader in(bytes, h, path);
  for (const Element& e : h.elements) {
    if (e.name == "vertex") {
      read_vertices(in, e, path, out);
    } else if (e.name == "face") {
      read_faces(in, e, vertex_count, path, out);
    } else {  // edges, materials and the like: read past them
      for (uint64_t row = 0; row < e.count; ++row)
        for (const Property& p : e.properties) {
          in.at(e, row, p);
          if (p.list_count)
            skip_list(in, p);
          else
            in.value(p.value);
        }
    }
  }
  return out;
}

}  // namespace posefree
