#include "vdbscan/io/mesh_io.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "io_internal.h"
#include "vdbscan/core/atomic_file.h"
#include "vdbscan/core/error.h"
#include "vdbscan/geometry/mesh_topology.h"

namespace vdbscan {

namespace mesh_io_internal {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Text helpers shared by the ASCII readers.

bool isSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f'; }

using io_internal::lowerExtension;

/// A token quoted for an error message, cut short so that a binary blob stays readable.
std::string quotedToken(std::string_view token) {
  std::string s;
  for (char c : token.substr(0, 40)) s += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  return "'" + s + (token.size() > 40 ? "...'" : "'");
}

bool parseDouble(std::string_view s, double& v) {
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool parseInt(std::string_view s, long long& v) {
  if (!s.empty() && s[0] == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

bool equalsNoCase(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) != std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

/// Splits a text into lines (without their '\n' or trailing '\r'), counting from line 1.
class Lines {
 public:
  explicit Lines(std::string_view text, std::size_t start = 0, int first_line = 1)
      : text_(text), pos_(start), line_(first_line - 1) {}
  bool next(std::string_view& out) {
    if (pos_ >= text_.size()) return false;
    const std::size_t end = std::min(text_.find('\n', pos_), text_.size());
    out = text_.substr(pos_, end - pos_);
    if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
    pos_ = end + 1;
    ++line_;
    return true;
  }
  int line() const { return line_; }
  std::size_t pos() const { return std::min(pos_, text_.size()); }

 private:
  std::string_view text_;
  std::size_t pos_;
  int line_;
};

/// Whitespace-separated tokens of one line, after cutting a '#' comment when asked.
void tokenize(std::string_view line, std::vector<std::string_view>& out, bool hash_comments) {
  out.clear();
  if (hash_comments) {
    const std::size_t hash = line.find('#');
    if (hash != std::string_view::npos) line = line.substr(0, hash);
  }
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && isSpace(line[i])) ++i;
    const std::size_t b = i;
    while (i < line.size() && !isSpace(line[i])) ++i;
    if (i > b) out.push_back(line.substr(b, i - b));
  }
}

bool finite3(const Eigen::Vector3d& p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

std::uint8_t unitToByte(double v) {
  if (!(v > 0)) return 0;  // also NaN
  if (v >= 1) return 255;
  return static_cast<std::uint8_t>(std::lround(v * 255.0));
}

std::uint8_t clampByte(double v) {
  if (!(v > 0)) return 0;
  if (v >= 255) return 255;
  return static_cast<std::uint8_t>(std::lround(v));
}

/// Adds a polygon: 3 corners -> triangle, 4 -> quad, more -> fan of triangles from corner 0.
void addPolygon(Mesh& mesh, const std::vector<int>& idx, std::int32_t label, bool labelled) {
  if (idx.size() == 4) {
    mesh.quads.emplace_back(idx[0], idx[1], idx[2], idx[3]);
    if (labelled) mesh.quad_labels.push_back(label);
    return;
  }
  for (std::size_t k = 1; k + 1 < idx.size(); ++k) {
    mesh.triangles.emplace_back(idx[0], idx[k], idx[k + 1]);
    if (labelled) mesh.triangle_labels.push_back(label);
  }
}

bool hostIsBigEndian() {
  const std::uint16_t one = 1;
  std::uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 0;
}

// ---------------------------------------------------------------------------------------------
// PLY

enum class PlyType { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };
enum class PlyFormat { Ascii, BinaryLittle, BinaryBig };

bool plyTypeFromName(std::string_view name, PlyType& t) {
  static const struct {
    const char* name;
    PlyType type;
  } table[] = {{"char", PlyType::Int8},      {"int8", PlyType::Int8},       {"uchar", PlyType::UInt8},
               {"uint8", PlyType::UInt8},    {"short", PlyType::Int16},     {"int16", PlyType::Int16},
               {"ushort", PlyType::UInt16},  {"uint16", PlyType::UInt16},   {"int", PlyType::Int32},
               {"int32", PlyType::Int32},    {"uint", PlyType::UInt32},     {"uint32", PlyType::UInt32},
               {"float", PlyType::Float32},  {"float32", PlyType::Float32}, {"double", PlyType::Float64},
               {"float64", PlyType::Float64}};
  for (const auto& e : table) {
    if (name == e.name) {
      t = e.type;
      return true;
    }
  }
  return false;
}

std::size_t plySize(PlyType t) {
  switch (t) {
    case PlyType::Int8:
    case PlyType::UInt8:
      return 1;
    case PlyType::Int16:
    case PlyType::UInt16:
      return 2;
    case PlyType::Int32:
    case PlyType::UInt32:
    case PlyType::Float32:
      return 4;
    case PlyType::Float64:
      return 8;
  }
  return 1;
}

bool plyIsInteger(PlyType t) { return t != PlyType::Float32 && t != PlyType::Float64; }

const char* plyTypeName(PlyType t) {
  switch (t) {
    case PlyType::Int8:
      return "char";
    case PlyType::UInt8:
      return "uchar";
    case PlyType::Int16:
      return "short";
    case PlyType::UInt16:
      return "ushort";
    case PlyType::Int32:
      return "int";
    case PlyType::UInt32:
      return "uint";
    case PlyType::Float32:
      return "float";
    case PlyType::Float64:
      return "double";
  }
  return "?";
}

void plyIntegerRange(PlyType t, long long& lo, long long& hi) {
  switch (t) {
    case PlyType::Int8:
      lo = -128, hi = 127;
      return;
    case PlyType::UInt8:
      lo = 0, hi = 255;
      return;
    case PlyType::Int16:
      lo = -32768, hi = 32767;
      return;
    case PlyType::UInt16:
      lo = 0, hi = 65535;
      return;
    case PlyType::Int32:
      lo = std::numeric_limits<std::int32_t>::min(), hi = std::numeric_limits<std::int32_t>::max();
      return;
    default:
      lo = 0, hi = std::numeric_limits<std::uint32_t>::max();
      return;
  }
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::Float32;  // item type for a list
  bool list = false;
  PlyType count_type = PlyType::UInt8;
};

struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> properties;
  int line = 0;  // header line that declares it

  int find(std::string_view n) const {
    for (std::size_t i = 0; i < properties.size(); ++i) {
      if (properties[i].name == n) return static_cast<int>(i);
    }
    return -1;
  }
  std::size_t minBytes() const {
    std::size_t s = 0;
    for (const auto& p : properties) s += plySize(p.list ? p.count_type : p.type);
    return s;
  }
};

struct PlyHeader {
  PlyFormat format = PlyFormat::Ascii;
  std::vector<PlyElement> elements;
  std::size_t body_start = 0;
  int body_line = 1;  // line of the first body byte (ASCII)
};

PlyHeader parsePlyHeader(const std::string& file, std::string_view text) {
  PlyHeader h;
  Lines lines(text);
  std::string_view line;
  std::vector<std::string_view> tok;
  if (!lines.next(line) || line != "ply") {
    throw InputError(file, 1, "not a PLY file (the first line must be 'ply')");
  }
  bool have_format = false;
  while (true) {
    if (!lines.next(line)) {
      throw InputError(file, lines.line(), "PLY header has no 'end_header' line");
    }
    const int ln = lines.line();
    tokenize(line, tok, false);
    if (tok.empty()) continue;
    const std::string_view key = tok[0];
    if (key == "comment" || key == "obj_info") continue;
    if (key == "end_header") {
      if (tok.size() != 1) throw InputError(file, ln, "unexpected text after 'end_header'");
      break;
    }
    if (key == "format") {
      if (tok.size() != 3) throw InputError(file, ln, "expected 'format TYPE 1.0'");
      if (tok[1] == "ascii") {
        h.format = PlyFormat::Ascii;
      } else if (tok[1] == "binary_little_endian") {
        h.format = PlyFormat::BinaryLittle;
      } else if (tok[1] == "binary_big_endian") {
        h.format = PlyFormat::BinaryBig;
      } else {
        throw InputError(file, ln, "unknown PLY format " + quotedToken(tok[1]));
      }
      have_format = true;
    } else if (key == "element") {
      long long count = 0;
      if (tok.size() != 3) throw InputError(file, ln, "expected 'element NAME COUNT'");
      if (!parseInt(tok[2], count) || count < 0) {
        throw InputError(file, ln, "element count " + quotedToken(tok[2]) + " is not a non-negative integer");
      }
      for (const auto& e : h.elements) {
        if (e.name == tok[1])
          throw InputError(file, ln, "element " + quotedToken(tok[1]) + " declared twice");
      }
      PlyElement e;
      e.name = std::string(tok[1]);
      e.count = count;
      e.line = ln;
      h.elements.push_back(std::move(e));
    } else if (key == "property") {
      if (h.elements.empty()) throw InputError(file, ln, "property before any element");
      PlyProperty p;
      if (tok.size() == 5 && tok[1] == "list") {
        p.list = true;
        if (!plyTypeFromName(tok[2], p.count_type)) {
          throw InputError(file, ln, "unknown PLY type " + quotedToken(tok[2]));
        }
        if (!plyIsInteger(p.count_type)) {
          throw InputError(file, ln, "list count type must be an integer type, not " + quotedToken(tok[2]));
        }
        if (!plyTypeFromName(tok[3], p.type)) {
          throw InputError(file, ln, "unknown PLY type " + quotedToken(tok[3]));
        }
        p.name = std::string(tok[4]);
      } else if (tok.size() == 3) {
        if (!plyTypeFromName(tok[1], p.type)) {
          throw InputError(file, ln, "unknown PLY type " + quotedToken(tok[1]));
        }
        p.name = std::string(tok[2]);
      } else {
        throw InputError(file, ln, "expected 'property TYPE NAME' or 'property list COUNT_TYPE TYPE NAME'");
      }
      h.elements.back().properties.push_back(std::move(p));
    } else {
      throw InputError(file, ln, "unknown PLY header keyword " + quotedToken(key));
    }
  }
  if (!have_format) throw InputError(file, lines.line(), "PLY header has no 'format' line");
  h.body_start = lines.pos();
  h.body_line = lines.line() + 1;
  return h;
}

/// Reads scalars of the PLY body in either encoding, with every read bounds-checked and every
/// failure located (line for ASCII, byte offset for binary, and the element being read).
class PlyBody {
 public:
  PlyBody(const std::string& file, std::string_view data, const PlyHeader& h)
      : file_(file),
        data_(data),
        pos_(h.body_start),
        line_(h.body_line),
        ascii_(h.format == PlyFormat::Ascii),
        swap_((h.format == PlyFormat::BinaryBig) != hostIsBigEndian()) {}

  bool ascii() const { return ascii_; }
  std::size_t remaining() const { return data_.size() - pos_; }

  void enter(const PlyElement& e, long long index) {
    element_ = &e;
    index_ = index;
    value_start_ = pos_;
  }

  [[noreturn]] void fail(const std::string& what) const {
    std::string where;
    if (element_) where = element_->name + " " + std::to_string(index_) + ": ";
    if (ascii_) throw InputError(file_, line_, where + what);
    throw InputError(file_, 0, "byte " + std::to_string(value_start_) + ", " + where + what);
  }

  double scalar(PlyType t) {
    value_start_ = pos_;
    return ascii_ ? asciiScalar(t) : binaryScalar(t);
  }

  /// A list length: a non-negative integer, and in binary no longer than the bytes left.
  std::size_t listLength(const PlyProperty& p) {
    const double n = scalar(p.count_type);
    if (n < 0) fail("negative list length " + std::to_string(static_cast<long long>(n)) + " in " + p.name);
    const auto len = static_cast<std::size_t>(n);
    if (!ascii_ && len > remaining() / plySize(p.type)) {
      fail("truncated binary body: list " + p.name + " of " + std::to_string(len) + " " +
           plyTypeName(p.type) + " needs " + std::to_string(len * plySize(p.type)) + " bytes, " +
           std::to_string(remaining()) + " left");
    }
    return len;
  }

  void skip(const PlyProperty& p) {
    if (!p.list) {
      scalar(p.type);
      return;
    }
    const std::size_t n = listLength(p);
    if (!ascii_) {
      pos_ += n * plySize(p.type);
      return;
    }
    for (std::size_t k = 0; k < n; ++k) scalar(p.type);
  }

  /// ASCII: nothing but white space may follow the last element. Binary: trailing bytes are
  /// tolerated (some writers pad), since they cannot be told apart from padding.
  void finish() {
    element_ = nullptr;
    if (!ascii_) return;
    skipSpace();
    if (pos_ < data_.size()) fail("unexpected data after the last element: " + quotedToken(token()));
  }

 private:
  void skipSpace() {
    while (pos_ < data_.size() && isSpace(data_[pos_])) {
      if (data_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }
  std::string_view token() {
    const std::size_t b = pos_;
    while (pos_ < data_.size() && !isSpace(data_[pos_])) ++pos_;
    return data_.substr(b, pos_ - b);
  }
  double asciiScalar(PlyType t) {
    skipSpace();
    if (pos_ >= data_.size()) {
      fail("unexpected end of file (the header declares " + std::to_string(element_ ? element_->count : 0) +
           " " + (element_ ? element_->name : std::string("?")) + " elements)");
    }
    const std::string_view tok = token();
    if (plyIsInteger(t)) {
      long long v = 0;
      if (!parseInt(tok, v))
        fail("non-numeric token " + quotedToken(tok) + " where an integer (" + plyTypeName(t) +
             ") is expected");
      long long lo, hi;
      plyIntegerRange(t, lo, hi);
      if (v < lo || v > hi) fail("value " + std::to_string(v) + " out of range for " + plyTypeName(t));
      return static_cast<double>(v);
    }
    double v = 0;
    if (!parseDouble(tok, v)) fail("non-numeric token " + quotedToken(tok) + " where a number is expected");
    return v;
  }
  double binaryScalar(PlyType t) {
    const std::size_t n = plySize(t);
    if (n > remaining()) {
      fail("truncated binary body: " + std::to_string(remaining()) + " bytes left, " + plyTypeName(t) +
           " needs " + std::to_string(n));
    }
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, n);
    pos_ += n;
    if (swap_) std::reverse(b, b + n);
    switch (t) {
      case PlyType::Int8: {
        std::int8_t v;
        std::memcpy(&v, b, 1);
        return v;
      }
      case PlyType::UInt8:
        return b[0];
      case PlyType::Int16: {
        std::int16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::UInt16: {
        std::uint16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::Int32: {
        std::int32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::UInt32: {
        std::uint32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::Float32: {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::Float64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0;
  }

  const std::string& file_;
  std::string_view data_;
  std::size_t pos_;
  int line_;
  bool ascii_;
  bool swap_;
  const PlyElement* element_ = nullptr;
  long long index_ = 0;
  std::size_t value_start_ = 0;  // where the value being read starts (binary error offsets)
};

Mesh readPly(const std::string& file, const std::string& data) {
  const PlyHeader h = parsePlyHeader(file, data);
  const PlyElement* vertex_el = nullptr;
  for (const auto& e : h.elements) {
    if (e.name == "vertex") vertex_el = &e;
  }
  if (!vertex_el) throw InputError(file, 0, "PLY header declares no 'vertex' element");
  const long long n_vertices = vertex_el->count;
  if (n_vertices > std::numeric_limits<std::int32_t>::max()) {
    throw InputError(file, vertex_el->line, "too many vertices (" + std::to_string(n_vertices) + ")");
  }

  // Roles of the vertex and face properties.
  int px = vertex_el->find("x"), py = vertex_el->find("y"), pz = vertex_el->find("z");
  for (int p : {px, py, pz}) {
    if (p < 0 || vertex_el->properties[p].list) {
      throw InputError(file, vertex_el->line, "vertex element needs scalar properties x, y and z");
    }
  }
  const int pnx = vertex_el->find("nx"), pny = vertex_el->find("ny"), pnz = vertex_el->find("nz");
  const bool has_normals = pnx >= 0 && pny >= 0 && pnz >= 0 && !vertex_el->properties[pnx].list &&
                           !vertex_el->properties[pny].list && !vertex_el->properties[pnz].list;
  int pr = vertex_el->find("red"), pg = vertex_el->find("green"), pb = vertex_el->find("blue");
  if (pr < 0 || pg < 0 || pb < 0) {
    pr = vertex_el->find("diffuse_red"), pg = vertex_el->find("diffuse_green"),
    pb = vertex_el->find("diffuse_blue");
  }
  const bool has_colors = pr >= 0 && pg >= 0 && pb >= 0 && !vertex_el->properties[pr].list &&
                          !vertex_el->properties[pg].list && !vertex_el->properties[pb].list;
  const bool colors_unit = has_colors && !plyIsInteger(vertex_el->properties[pr].type);

  Mesh mesh;
  PlyBody body(file, data, h);
  std::vector<double> values;
  std::vector<int> idx;
  for (const PlyElement& e : h.elements) {
    body.enter(e, 0);
    if (e.properties.empty() || e.count == 0) continue;
    // The smallest possible element tells at once whether the declared count can fit.
    if (!body.ascii() && static_cast<unsigned long long>(e.count) > body.remaining() / e.minBytes()) {
      body.fail("truncated binary body: the header declares " + std::to_string(e.count) + " " + e.name +
                " elements of at least " + std::to_string(e.minBytes()) + " bytes, only " +
                std::to_string(body.remaining()) + " bytes follow");
    }
    const std::size_t reserve = static_cast<std::size_t>(
        std::min<unsigned long long>(static_cast<unsigned long long>(e.count), data.size() / 2 + 1));

    if (&e == vertex_el) {
      mesh.vertices.reserve(reserve);
      if (has_normals) mesh.normals.reserve(reserve);
      if (has_colors) mesh.colors.reserve(reserve);
      values.assign(e.properties.size(), 0.0);
      for (long long i = 0; i < e.count; ++i) {
        body.enter(e, i);
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          if (e.properties[k].list) {
            body.skip(e.properties[k]);
          } else {
            values[k] = body.scalar(e.properties[k].type);
          }
        }
        const Eigen::Vector3d p(values[px], values[py], values[pz]);
        if (!finite3(p)) body.fail("non-finite vertex coordinate");
        mesh.vertices.push_back(p);
        if (has_normals) {
          mesh.normals.emplace_back(static_cast<float>(values[pnx]), static_cast<float>(values[pny]),
                                    static_cast<float>(values[pnz]));
        }
        if (has_colors) {
          if (colors_unit) {
            mesh.colors.push_back({unitToByte(values[pr]), unitToByte(values[pg]), unitToByte(values[pb])});
          } else {
            mesh.colors.push_back({clampByte(values[pr]), clampByte(values[pg]), clampByte(values[pb])});
          }
        }
      }
    } else if (e.name == "face") {
      int pi = e.find("vertex_indices");
      if (pi < 0) pi = e.find("vertex_index");
      if (pi < 0 || !e.properties[pi].list) {
        throw InputError(file, e.line, "face element has no 'vertex_indices' list property");
      }
      const int pl = e.find("label");
      const bool labelled = pl >= 0 && !e.properties[pl].list;
      mesh.triangles.reserve(reserve);
      for (long long i = 0; i < e.count; ++i) {
        body.enter(e, i);
        std::int32_t label = 0;
        idx.clear();
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (static_cast<int>(k) == pi) {
            const std::size_t n = body.listLength(p);
            if (n < 3) body.fail("face has " + std::to_string(n) + " vertices, at least 3 are needed");
            for (std::size_t c = 0; c < n; ++c) {
              const double v = body.scalar(p.type);
              if (!(v >= 0 && v < static_cast<double>(n_vertices)) || v != std::floor(v)) {
                body.fail("vertex index " + std::to_string(v) + " out of range [0, " +
                          std::to_string(n_vertices) + ")");
              }
              idx.push_back(static_cast<int>(v));
            }
          } else if (static_cast<int>(k) == pl && labelled) {
            const double v = body.scalar(p.type);
            if (!(v >= std::numeric_limits<std::int32_t>::min() &&
                  v <= std::numeric_limits<std::int32_t>::max()) ||
                v != std::floor(v)) {
              body.fail("label " + std::to_string(v) + " is not a 32-bit integer");
            }
            label = static_cast<std::int32_t>(v);
          } else {
            body.skip(p);
          }
        }
        addPolygon(mesh, idx, label, labelled);
      }
    } else {
      for (long long i = 0; i < e.count; ++i) {
        body.enter(e, i);
        for (const auto& p : e.properties) body.skip(p);
      }
    }
  }
  body.finish();
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// OBJ

/// Parses one face corner "v", "v/t", "v//n" or "v/t/n" into raw (unresolved, 1-based or
/// negative) indices; 0 means absent for t and n.
bool parseObjCorner(std::string_view s, long long& v, long long& t, long long& n) {
  t = n = 0;
  const std::size_t a = s.find('/');
  if (a == std::string_view::npos) return parseInt(s, v) && v != 0;
  if (!parseInt(s.substr(0, a), v) || v == 0) return false;
  const std::string_view rest = s.substr(a + 1);
  const std::size_t b = rest.find('/');
  if (b == std::string_view::npos) return parseInt(rest, t) && t != 0;
  if (b > 0 && (!parseInt(rest.substr(0, b), t) || t == 0)) return false;
  return parseInt(rest.substr(b + 1), n) && n != 0;
}

Mesh readObj(const std::string& file, const std::string& data) {
  Mesh mesh;
  std::vector<Eigen::Vector3f> vn;
  std::vector<std::array<double, 3>> rgb;  // per vertex, NaN when the vertex had none
  bool any_rgb = false;
  long long vt_count = 0;
  // Every corner's resolved normal index (-1 none), and each face's line, for the checks that
  // can only be made once all vertices are known.
  std::vector<int> corner_normal;
  bool all_corners_have_normals = true;
  struct PendingFace {
    std::size_t first_corner;
    int corners;
    int line;
  };
  std::vector<PendingFace> faces;
  std::vector<int> corner_vertex;

  {
    // Counting the statements first spares the vectors their repeated growth on big files.
    std::size_t v_lines = 0, f_lines = 0;
    for (std::size_t b = 0; b < data.size();) {
      if (b + 1 < data.size() && data[b + 1] == ' ') {
        v_lines += data[b] == 'v';
        f_lines += data[b] == 'f';
      }
      const std::size_t e = data.find('\n', b);
      if (e == std::string::npos) break;
      b = e + 1;
    }
    mesh.vertices.reserve(v_lines);
    rgb.reserve(v_lines);
    faces.reserve(f_lines);
    corner_vertex.reserve(3 * f_lines);
    corner_normal.reserve(3 * f_lines);
    mesh.triangles.reserve(f_lines);
  }
  Lines lines(data);
  std::string_view line;
  std::vector<std::string_view> tok;
  int unknown_line = 0;  // the first line that is no OBJ statement (a text file named .obj)
  std::string unknown_key;
  while (lines.next(line)) {
    tokenize(line, tok, true);
    if (tok.empty()) continue;
    const int ln = lines.line();
    const std::string_view key = tok[0];
    if (unknown_line == 0 && key != "v" && key != "vn" && key != "vt" && key != "f" && key != "o" &&
        key != "g" && key != "s" && key != "usemtl" && key != "mtllib" && key != "l" && key != "p" &&
        key != "vp" && key != "mg" && key != "cstype" && key != "deg" && key != "curv" && key != "curv2" &&
        key != "surf" && key != "parm" && key != "end" && key != "lod" && key != "shadow_obj" &&
        key != "trace_obj" && key != "bevel" && key != "c_interp" && key != "d_interp") {
      unknown_line = ln;
      unknown_key = std::string(key.substr(0, 40));
    }
    auto number = [&](std::size_t i) {
      double v = 0;
      if (!parseDouble(tok[i], v)) {
        throw InputError(file, ln,
                         "non-numeric token " + quotedToken(tok[i]) + " in '" + std::string(key) + "'");
      }
      return v;
    };
    if (key == "v") {
      if (tok.size() != 4 && tok.size() != 5 && tok.size() != 7) {
        throw InputError(
            file, ln,
            "'v' needs x y z, x y z w, or x y z r g b; got " + std::to_string(tok.size() - 1) + " values");
      }
      const Eigen::Vector3d p(number(1), number(2), number(3));
      if (tok.size() == 5) number(4);  // the weight of rational curves; meaningless for meshes
      if (!finite3(p)) throw InputError(file, ln, "non-finite vertex coordinate");
      if (mesh.vertices.size() >= static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
        throw InputError(file, ln, "too many vertices");
      }
      mesh.vertices.push_back(p);
      if (tok.size() == 7) {
        rgb.push_back({number(4), number(5), number(6)});
        any_rgb = true;
      } else {
        const double nan = std::numeric_limits<double>::quiet_NaN();
        rgb.push_back({nan, nan, nan});
      }
    } else if (key == "vn") {
      if (tok.size() != 4) throw InputError(file, ln, "'vn' needs 3 values");
      vn.emplace_back(static_cast<float>(number(1)), static_cast<float>(number(2)),
                      static_cast<float>(number(3)));
    } else if (key == "vt") {
      ++vt_count;
    } else if (key == "f") {
      if (tok.size() < 4) {
        throw InputError(file, ln,
                         "face has " + std::to_string(tok.size() - 1) + " corners, at least 3 are needed");
      }
      faces.push_back({corner_vertex.size(), static_cast<int>(tok.size() - 1), ln});
      const auto nv = static_cast<long long>(mesh.vertices.size());
      const auto nn = static_cast<long long>(vn.size());
      for (std::size_t c = 1; c < tok.size(); ++c) {
        long long v, t, n;
        if (!parseObjCorner(tok[c], v, t, n)) {
          throw InputError(file, ln,
                           "bad face corner " + quotedToken(tok[c]) + " (expected v, v/t, v//n or v/t/n)");
        }
        // Negative indices count back from the last element defined so far.
        const long long rv = v < 0 ? nv + v : v - 1;
        const long long rt = t < 0 ? vt_count + t : t - 1;
        const long long rn = n < 0 ? nn + n : n - 1;
        if (rv < 0 || (v < 0 && rv >= nv)) {
          throw InputError(file, ln, "vertex index " + std::to_string(v) + " out of range");
        }
        if (t != 0 && rt < 0)
          throw InputError(file, ln, "texture index " + std::to_string(t) + " out of range");
        if (n != 0 && rn < 0)
          throw InputError(file, ln, "normal index " + std::to_string(n) + " out of range");
        // Positive indices may point past what is defined so far (checked once all is read).
        const long long int_max = std::numeric_limits<std::int32_t>::max();
        corner_vertex.push_back(static_cast<int>(std::min(rv, int_max)));
        if (n == 0) all_corners_have_normals = false;
        corner_normal.push_back(n == 0 ? -1 : static_cast<int>(std::min(rn, int_max)));
      }
    }
    // Other statements (o, g, s, usemtl, mtllib, l, p, vp, ...) carry nothing a Mesh keeps.
  }
  if (mesh.vertices.empty() && faces.empty() && unknown_line > 0) {
    throw InputError(file, unknown_line,
                     "not an OBJ file: no vertex or face, and '" + unknown_key + "' is no OBJ statement");
  }

  const auto nv = static_cast<long long>(mesh.vertices.size());
  const auto nn = static_cast<long long>(vn.size());
  std::vector<int> idx;
  const bool use_normals = all_corners_have_normals && !faces.empty() && !vn.empty();
  if (use_normals) mesh.normals.assign(mesh.vertices.size(), Eigen::Vector3f::Zero());
  std::vector<char> normal_set(use_normals ? mesh.vertices.size() : 0, 0);
  for (const PendingFace& f : faces) {
    idx.clear();
    for (int c = 0; c < f.corners; ++c) {
      const int v = corner_vertex[f.first_corner + c];
      if (v >= nv) {
        throw InputError(file, f.line,
                         "vertex index " + std::to_string(static_cast<long long>(v) + 1) +
                             " out of range [1, " + std::to_string(nv) + "]");
      }
      const int n = corner_normal[f.first_corner + c];
      if (n >= nn) {
        throw InputError(file, f.line,
                         "normal index " + std::to_string(static_cast<long long>(n) + 1) +
                             " out of range [1, " + std::to_string(nn) + "]");
      }
      if (use_normals && !normal_set[v]) {
        mesh.normals[v] = vn[n];
        normal_set[v] = 1;
      }
      idx.push_back(v);
    }
    addPolygon(mesh, idx, 0, false);
  }
  if (any_rgb) {
    // Colours are 0..1 by the common convention; a file with any value above 1 uses 0..255.
    bool bytes = false;
    for (const auto& c : rgb) {
      for (double x : c) bytes = bytes || x > 1.0;
    }
    mesh.colors.reserve(rgb.size());
    for (const auto& c : rgb) {
      if (std::isnan(c[0])) {
        mesh.colors.push_back({128, 128, 128});
      } else if (bytes) {
        mesh.colors.push_back({clampByte(c[0]), clampByte(c[1]), clampByte(c[2])});
      } else {
        mesh.colors.push_back({unitToByte(c[0]), unitToByte(c[1]), unitToByte(c[2])});
      }
    }
  }
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// STL

float readFloatLE(const char* p) {
  unsigned char b[4];
  std::memcpy(b, p, 4);
  if (hostIsBigEndian()) std::reverse(b, b + 4);
  float v;
  std::memcpy(&v, b, 4);
  return v;
}

std::uint32_t readU32LE(const char* p) {
  const auto* b = reinterpret_cast<const unsigned char*>(p);
  return static_cast<std::uint32_t>(b[0]) | static_cast<std::uint32_t>(b[1]) << 8 |
         static_cast<std::uint32_t>(b[2]) << 16 | static_cast<std::uint32_t>(b[3]) << 24;
}

Mesh readStlBinary(const std::string& file, const std::string& data) {
  const std::uint32_t n = readU32LE(data.data() + 80);
  if (3ull * n > static_cast<unsigned long long>(std::numeric_limits<std::int32_t>::max())) {
    throw InputError(file, 0, "byte 80: " + std::to_string(n) + " triangles is more than a Mesh can index");
  }
  Mesh soup;
  soup.vertices.reserve(3 * static_cast<std::size_t>(n));
  soup.triangles.reserve(n);
  for (std::uint32_t i = 0; i < n; ++i) {
    const std::size_t at = 84 + 50 * static_cast<std::size_t>(i);
    const int base = static_cast<int>(soup.vertices.size());
    for (int k = 0; k < 3; ++k) {
      const char* p = data.data() + at + 12 + 12 * k;
      const Eigen::Vector3d v(readFloatLE(p), readFloatLE(p + 4), readFloatLE(p + 8));
      if (!finite3(v)) {
        throw InputError(file, 0,
                         "byte " + std::to_string(at + 12 + 12 * k) + ", triangle " + std::to_string(i) +
                             ": non-finite vertex coordinate");
      }
      soup.vertices.push_back(v);
    }
    soup.triangles.emplace_back(base, base + 1, base + 2);
  }
  return soup;
}

Mesh readStlAscii(const std::string& file, const std::string& data) {
  Mesh soup;
  Lines lines(data);
  std::string_view line;
  std::vector<std::string_view> tok;
  enum class State { Outside, InSolid, InFacet, InLoop, AfterLoop } state = State::Outside;
  std::vector<int> loop;
  bool saw_solid = false;
  while (lines.next(line)) {
    tokenize(line, tok, false);
    if (tok.empty()) continue;
    const int ln = lines.line();
    const std::string_view key = tok[0];
    auto expect = [&](bool ok, const char* what) {
      if (!ok) throw InputError(file, ln, std::string("expected ") + what + ", found " + quotedToken(line));
    };
    switch (state) {
      case State::Outside:
        expect(equalsNoCase(key, "solid"), "'solid'");
        saw_solid = true;
        state = State::InSolid;
        break;
      case State::InSolid:
        if (equalsNoCase(key, "endsolid")) {
          state = State::Outside;
          break;
        }
        expect(equalsNoCase(key, "facet") && tok.size() == 5 && equalsNoCase(tok[1], "normal"),
               "'facet normal nx ny nz' or 'endsolid'");
        for (int k = 2; k < 5; ++k) {
          double v;
          if (!parseDouble(tok[k], v))
            throw InputError(file, ln, "non-numeric token " + quotedToken(tok[k]) + " in facet normal");
        }
        state = State::InFacet;
        break;
      case State::InFacet:
        expect(equalsNoCase(key, "outer") && tok.size() == 2 && equalsNoCase(tok[1], "loop"), "'outer loop'");
        loop.clear();
        state = State::InLoop;
        break;
      case State::InLoop:
        if (equalsNoCase(key, "endloop")) {
          if (loop.size() < 3) {
            throw InputError(file, ln,
                             "facet has " + std::to_string(loop.size()) + " vertices, at least 3 are needed");
          }
          addPolygon(soup, loop, 0, false);
          state = State::AfterLoop;
          break;
        }
        expect(equalsNoCase(key, "vertex") && tok.size() == 4, "'vertex x y z' or 'endloop'");
        {
          Eigen::Vector3d v;
          for (int k = 0; k < 3; ++k) {
            if (!parseDouble(tok[k + 1], v[k])) {
              throw InputError(file, ln, "non-numeric token " + quotedToken(tok[k + 1]) + " in vertex");
            }
          }
          if (!finite3(v)) throw InputError(file, ln, "non-finite vertex coordinate");
          if (soup.vertices.size() >= static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max())) {
            throw InputError(file, ln, "too many vertices");
          }
          loop.push_back(static_cast<int>(soup.vertices.size()));
          soup.vertices.push_back(v);
        }
        break;
      case State::AfterLoop:
        expect(equalsNoCase(key, "endfacet"), "'endfacet'");
        state = State::InSolid;
        break;
    }
  }
  if (!saw_solid) throw InputError(file, 0, "empty STL file");
  if (state != State::Outside) {
    throw InputError(file, lines.line(), "unexpected end of file inside a solid (missing 'endsolid')");
  }
  return soup;
}

Mesh readStl(const std::string& file, const std::string& data) {
  Mesh soup;
  // The size formula decides: some binary writers start their 80-byte header with "solid".
  if (data.size() >= 84 && 84 + 50ull * readU32LE(data.data() + 80) == data.size()) {
    soup = readStlBinary(file, data);
  } else {
    std::size_t i = 0;
    while (i < data.size() && isSpace(data[i])) ++i;
    if (data.size() - i >= 5 && equalsNoCase(std::string_view(data).substr(i, 5), "solid")) {
      soup = readStlAscii(file, data);
    } else if (data.size() >= 84) {
      const std::uint32_t n = readU32LE(data.data() + 80);
      throw InputError(file, 0,
                       "byte 80: binary STL declares " + std::to_string(n) + " triangles (" +
                           std::to_string(84 + 50ull * n) + " bytes) but the file has " +
                           std::to_string(data.size()) + " bytes (truncated or corrupted)");
    } else {
      throw InputError(file, 0,
                       "not an STL file: " + std::to_string(data.size()) +
                           " bytes, too short for binary STL and no 'solid' keyword");
    }
  }
  return weldVertices(soup, 0.0);
}

// ---------------------------------------------------------------------------------------------
// OFF

Mesh readOff(const std::string& file, const std::string& data) {
  Lines lines(data);
  std::string_view line;
  std::vector<std::string_view> tok;
  auto next_tokens = [&]() {
    while (lines.next(line)) {
      tokenize(line, tok, true);
      if (!tok.empty()) return true;
    }
    return false;
  };
  if (!next_tokens()) throw InputError(file, 0, "empty OFF file");
  std::string_view magic = tok[0];
  if (magic.size() < 3 || magic.substr(magic.size() - 3) != "OFF") {
    throw InputError(file, lines.line(), "not an OFF file (expected 'OFF', 'COFF', 'NOFF' or 'CNOFF')");
  }
  const std::string_view prefix = magic.substr(0, magic.size() - 3);
  bool has_c = false, has_n = false;
  for (char c : prefix) {
    if (c == 'C' && !has_c) {
      has_c = true;
    } else if (c == 'N' && !has_n) {
      has_n = true;
    } else {
      throw InputError(
          file, lines.line(),
          "unsupported OFF variant " + quotedToken(magic) + " (OFF, COFF, NOFF, CNOFF are read)");
    }
  }
  std::vector<std::string_view> counts(tok.begin() + 1, tok.end());
  if (counts.size() == 1 && counts[0] == "BINARY") {
    throw InputError(file, lines.line(), "binary OFF is not supported");
  }
  if (counts.empty()) {
    if (!next_tokens()) throw InputError(file, lines.line(), "missing vertex and face counts");
    counts = tok;
  }
  long long nv = 0, nf = 0, ne = 0;
  if (counts.size() < 2 || counts.size() > 3 || !parseInt(counts[0], nv) || !parseInt(counts[1], nf) ||
      (counts.size() == 3 && !parseInt(counts[2], ne)) || nv < 0 || nf < 0) {
    throw InputError(file, lines.line(), "expected 'VERTICES FACES [EDGES]' as non-negative integers");
  }
  if (nv > std::numeric_limits<std::int32_t>::max())
    throw InputError(file, lines.line(), "too many vertices");

  Mesh mesh;
  const auto cap =
      static_cast<std::size_t>(std::min<long long>(nv, static_cast<long long>(data.size() / 4 + 1)));
  mesh.vertices.reserve(cap);
  const std::size_t base = 3 + (has_n ? 3 : 0);
  for (long long i = 0; i < nv; ++i) {
    if (!next_tokens()) {
      throw InputError(file, lines.line(),
                       "file ends after " + std::to_string(i) + " of " + std::to_string(nv) +
                           " vertices (wrong vertex count?)");
    }
    const int ln = lines.line();
    const std::size_t want_min = base + (has_c ? 3 : 0), want_max = base + (has_c ? 4 : 0);
    if (tok.size() < want_min || tok.size() > want_max) {
      throw InputError(file, ln,
                       "vertex " + std::to_string(i) + " has " + std::to_string(tok.size()) +
                           " values, expected " + std::to_string(want_min) +
                           (want_max != want_min ? " or " + std::to_string(want_max) : std::string()));
    }
    double v[10];
    for (std::size_t k = 0; k < tok.size(); ++k) {
      if (!parseDouble(tok[k], v[k])) throw InputError(file, ln, "non-numeric token " + quotedToken(tok[k]));
    }
    const Eigen::Vector3d p(v[0], v[1], v[2]);
    if (!finite3(p)) throw InputError(file, ln, "non-finite vertex coordinate");
    mesh.vertices.push_back(p);
    if (has_n)
      mesh.normals.emplace_back(static_cast<float>(v[3]), static_cast<float>(v[4]), static_cast<float>(v[5]));
    if (has_c) {
      // Integers are 0..255, numbers with a decimal point or exponent are 0..1 (Geomview).
      bool unit = false;
      for (std::size_t k = base; k < tok.size(); ++k) {
        unit = unit || tok[k].find_first_of(".eE") != std::string_view::npos;
      }
      Color c;
      for (int k = 0; k < 3; ++k) c[k] = unit ? unitToByte(v[base + k]) : clampByte(v[base + k]);
      mesh.colors.push_back(c);
    }
  }
  std::vector<int> idx;
  for (long long i = 0; i < nf; ++i) {
    if (!next_tokens()) {
      throw InputError(file, lines.line(),
                       "file ends after " + std::to_string(i) + " of " + std::to_string(nf) + " faces");
    }
    const int ln = lines.line();
    long long n = 0;
    if (!parseInt(tok[0], n))
      throw InputError(file, ln, "non-numeric token " + quotedToken(tok[0]) + " as face size");
    if (n < 3)
      throw InputError(file, ln, "face has " + std::to_string(n) + " vertices, at least 3 are needed");
    if (static_cast<long long>(tok.size()) - 1 < n) {
      throw InputError(
          file, ln,
          "face lists " + std::to_string(tok.size() - 1) + " of its " + std::to_string(n) + " vertices");
    }
    idx.clear();
    for (long long k = 1; k <= n; ++k) {  // a face colour may follow; it is not kept
      long long v = 0;
      if (!parseInt(tok[k], v))
        throw InputError(file, ln, "non-numeric token " + quotedToken(tok[k]) + " as vertex index");
      if (v < 0 || v >= nv) {
        throw InputError(
            file, ln, "vertex index " + std::to_string(v) + " out of range [0, " + std::to_string(nv) + ")");
      }
      idx.push_back(static_cast<int>(v));
    }
    addPolygon(mesh, idx, 0, false);
  }
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// Writers

/// A FILE* with a large buffer and checked writes; errors name the target, not the temp file.
class OutFile {
 public:
  OutFile(const std::string& tmp, const std::string& target) : target_(target) {
    f_ = std::fopen(tmp.c_str(), "wb");
    if (!f_) throw IoError(target + ": cannot open for writing: " + std::strerror(errno));
    buf_.reserve(kBuf);
  }
  ~OutFile() {
    if (f_) std::fclose(f_);
  }
  OutFile(const OutFile&) = delete;
  OutFile& operator=(const OutFile&) = delete;

  void bytes(const void* p, std::size_t n) {
    buf_.append(static_cast<const char*>(p), n);
    if (buf_.size() >= kBuf) flush();
  }
  void text(std::string_view s) { bytes(s.data(), s.size()); }
  template <typename T>
  void le(T v) {  // little-endian scalar
    unsigned char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    if (hostIsBigEndian()) std::reverse(b, b + sizeof(T));
    bytes(b, sizeof(T));
  }
  void number(double v, bool full) {
    char s[32];
    const auto r =
        full ? std::to_chars(s, s + sizeof s, v) : std::to_chars(s, s + sizeof s, static_cast<float>(v));
    bytes(s, static_cast<std::size_t>(r.ptr - s));
  }
  void integer(long long v) {
    char s[24];
    const auto r = std::to_chars(s, s + sizeof s, v);
    bytes(s, static_cast<std::size_t>(r.ptr - s));
  }
  void close() {
    flush();
    const int rc = std::fclose(f_);
    f_ = nullptr;
    if (rc != 0) throw IoError(target_ + ": write failed (disk full?)");
  }

 private:
  static constexpr std::size_t kBuf = 1 << 20;
  void flush() {
    if (!buf_.empty() && std::fwrite(buf_.data(), 1, buf_.size(), f_) != buf_.size()) {
      throw IoError(target_ + ": write failed (disk full?)");
    }
    buf_.clear();
  }
  std::string target_;
  std::FILE* f_ = nullptr;
  std::string buf_;
};

void writePly(OutFile& out, const Mesh& mesh, const MeshWriteOptions& o) {
  const bool normals = o.normals && mesh.hasNormals();
  const bool colors = o.colors && mesh.hasColors();
  const bool labels = o.labels && mesh.hasLabels();
  const char* real = o.double_precision ? "double" : "float";
  std::string h = "ply\nformat binary_little_endian 1.0\ncomment written by vdbscan\n";
  h += "element vertex " + std::to_string(mesh.vertices.size()) + "\n";
  for (const char* c : {"x", "y", "z"}) h += std::string("property ") + real + " " + c + "\n";
  if (normals) h += "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  h += "element face " + std::to_string(mesh.faceCount()) + "\n";
  h += "property list uchar int vertex_indices\n";
  if (labels) h += "property int label\n";
  h += "end_header\n";
  out.text(h);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const auto& v = mesh.vertices[i];
    for (int k = 0; k < 3; ++k) {
      if (o.double_precision) {
        out.le(v[k]);
      } else {
        out.le(static_cast<float>(v[k]));
      }
    }
    if (normals) {
      for (int k = 0; k < 3; ++k) out.le(mesh.normals[i][k]);
    }
    if (colors) out.bytes(mesh.colors[i].data(), 3);
  }
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    out.le(std::uint8_t{3});
    for (int k = 0; k < 3; ++k) out.le(static_cast<std::int32_t>(mesh.triangles[i][k]));
    if (labels) out.le(mesh.triangle_labels[i]);
  }
  for (std::size_t i = 0; i < mesh.quads.size(); ++i) {
    out.le(std::uint8_t{4});
    for (int k = 0; k < 4; ++k) out.le(static_cast<std::int32_t>(mesh.quads[i][k]));
    if (labels) out.le(mesh.quad_labels[i]);
  }
}

void writeObj(OutFile& out, const Mesh& mesh, const MeshWriteOptions& o) {
  const bool normals = o.normals && mesh.hasNormals();
  const bool colors = o.colors && mesh.hasColors();
  out.text("# written by vdbscan\n");
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    out.text("v");
    for (int k = 0; k < 3; ++k) {
      out.text(" ");
      out.number(mesh.vertices[i][k], o.double_precision);
    }
    if (colors) {
      for (int k = 0; k < 3; ++k) {
        out.text(" ");
        out.number(mesh.colors[i][k] / 255.0, false);
      }
    }
    out.text("\n");
  }
  if (normals) {
    for (const auto& n : mesh.normals) {
      out.text("vn");
      for (int k = 0; k < 3; ++k) {
        out.text(" ");
        out.number(n[k], false);
      }
      out.text("\n");
    }
  }
  auto corner = [&](int v) {
    out.text(" ");
    out.integer(v + 1);
    if (normals) {
      out.text("//");
      out.integer(v + 1);
    }
  };
  for (const auto& t : mesh.triangles) {
    out.text("f");
    for (int k = 0; k < 3; ++k) corner(t[k]);
    out.text("\n");
  }
  for (const auto& q : mesh.quads) {
    out.text("f");
    for (int k = 0; k < 4; ++k) corner(q[k]);
    out.text("\n");
  }
}

void writeStl(OutFile& out, const Mesh& mesh) {
  const std::size_t n = mesh.triangles.size() + 2 * mesh.quads.size();
  if (n > std::numeric_limits<std::uint32_t>::max()) {
    throw InputError("STL cannot hold " + std::to_string(n) + " triangles");
  }
  // Must not start with "solid", or readers that trust that word would take it for ASCII.
  char header[80];
  std::memset(header, ' ', sizeof header);
  const char tag[] = "binary STL written by vdbscan";
  std::memcpy(header, tag, sizeof tag - 1);
  out.bytes(header, sizeof header);
  out.le(static_cast<std::uint32_t>(n));
  auto facet = [&](const Eigen::Vector3i& t) {
    const Eigen::Vector3f a = mesh.vertices[t[0]].cast<float>();
    const Eigen::Vector3f b = mesh.vertices[t[1]].cast<float>();
    const Eigen::Vector3f c = mesh.vertices[t[2]].cast<float>();
    const Eigen::Vector3d nd =
        (mesh.vertices[t[1]] - mesh.vertices[t[0]]).cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    const double len = nd.norm();
    const Eigen::Vector3f nrm = len > 0 ? Eigen::Vector3f((nd / len).cast<float>()) : Eigen::Vector3f::Zero();
    for (const Eigen::Vector3f* v : {&nrm, &a, &b, &c}) {
      for (int k = 0; k < 3; ++k) out.le((*v)[k]);
    }
    out.le(std::uint16_t{0});
  };
  for (const auto& t : mesh.triangles) facet(t);
  for (const auto& q : mesh.quads) {
    const auto pair = splitQuad(mesh.vertices, q);
    facet(pair[0]);
    facet(pair[1]);
  }
}

}  // namespace mesh_io_internal

using namespace mesh_io_internal;

namespace {

std::string readableExtension(const std::string& name) {
  const std::string ext = lowerExtension(name);
  if (ext != ".ply" && ext != ".obj" && ext != ".stl" && ext != ".off") {
    throw InputError(name + ": unknown mesh format " +
                     (ext.empty() ? std::string("(no extension)") : quotedToken(ext)) +
                     " (.ply, .obj, .stl and .off are read)");
  }
  return ext;
}

}  // namespace

Mesh parseMesh(const std::string& bytes, const std::string& name) {
  const std::string ext = readableExtension(name);
  Mesh mesh;
  if (ext == ".ply") {
    mesh = readPly(name, bytes);
  } else if (ext == ".obj") {
    mesh = readObj(name, bytes);
  } else if (ext == ".stl") {
    mesh = readStl(name, bytes);
  } else {
    mesh = readOff(name, bytes);
  }
  mesh.validate(name);  // internal invariant: the readers only produce valid meshes
  return mesh;
}

Mesh readMesh(const std::string& path) {
  readableExtension(path);
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw IoError(path + ": is a folder, not a mesh file");
  // One read into a buffer of the file's size: a stream copy of a large mesh file costs more
  // than parsing it.
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) {
    throw IoError(path + (fs::exists(path, ec) ? ": cannot be read: " + std::string(std::strerror(errno))
                                               : ": no such file"));
  }
  std::string bytes;
  const auto size = fs::file_size(path, ec);
  if (!ec) bytes.resize(static_cast<std::size_t>(size));
  std::size_t got = bytes.empty() ? 0 : std::fread(&bytes[0], 1, bytes.size(), f);
  bytes.resize(got);
  // Whatever the size said (a file still growing, a pipe), read to the end.
  char chunk[1 << 16];
  std::size_t n;
  while ((n = std::fread(chunk, 1, sizeof chunk, f)) > 0) bytes.append(chunk, n);
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) throw IoError(path + ": read failed");
  return parseMesh(bytes, path);
}

void writeMesh(const std::string& path, const Mesh& mesh, const MeshWriteOptions& options) {
  const std::string ext = lowerExtension(path);
  if (ext != ".ply" && ext != ".obj" && ext != ".stl") {
    throw InputError(path + ": cannot write mesh format " +
                     (ext.empty() ? std::string("(no extension)") : quotedToken(ext)) +
                     " (.ply, .obj and .stl are written)");
  }
  mesh.validate(path);
  writeFileAtomically(path, [&](const std::string& tmp) {
    OutFile out(tmp, path);
    if (ext == ".ply") {
      writePly(out, mesh, options);
    } else if (ext == ".obj") {
      writeObj(out, mesh, options);
    } else {
      writeStl(out, mesh);
    }
    out.close();
  });
}

}  // namespace vdbscan
