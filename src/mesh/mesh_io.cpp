#include "inflatable/mesh/mesh_io.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <ostream>
#include <sstream>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>

#include "inflatable/core/atomic_file.hpp"
#include "inflatable/core/error.hpp"
#include "inflatable/core/text_writer.hpp"
#include "inflatable/mesh/obj_io.hpp"

namespace inflatable::mesh {
namespace {

// ---- shared helpers ---------------------------------------------------------------------------------

[[noreturn]] void fail(const std::string& path, const std::string& msg) {
  throw Error(ErrorKind::Input, path + ": " + msg);
}

std::string str(long long v) { return std::to_string(v); }

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open file");
  try {  // reading a directory throws from the stream buffer
    std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!in.bad()) return data;
  } catch (const std::ios_base::failure&) {
  }
  fail(path, "cannot open file");
}

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v'; }

std::vector<std::string> split_ws(const std::string& s) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && is_space(s[i])) ++i;
    std::size_t j = i;
    while (j < s.size() && !is_space(s[j])) ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

// Whole-token number parsing (a number followed by anything else is not a number).
bool parse_double(const std::string& tok, double& v) {
  if (tok.empty()) return false;
  char* end = nullptr;
  v = std::strtod(tok.c_str(), &end);
  return end == tok.c_str() + tok.size();
}

bool parse_long(const std::string& tok, long long& v) {
  if (tok.empty()) return false;
  errno = 0;
  char* end = nullptr;
  v = std::strtoll(tok.c_str(), &end, 10);
  return end == tok.c_str() + tok.size() && errno == 0;
}

bool finite3(const Vec3& p) { return std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()); }

// Sequential reader over a file's bytes: text lines and binary blocks may be mixed (MSH, PLY).
class Cursor {
 public:
  explicit Cursor(const std::string& data) : data_(data) {}
  bool at_end() const { return pos_ >= data_.size(); }
  std::size_t remaining() const { return data_.size() - pos_; }
  std::size_t pos() const { return pos_; }
  int line_number() const { return line_; }
  // Next line without its "\n" / "\r\n"; false at the end of the data.
  bool line(std::string& out) {
    if (at_end()) return false;
    const std::size_t nl = data_.find('\n', pos_);
    const std::size_t end = nl == std::string::npos ? data_.size() : nl;
    out.assign(data_, pos_, end - pos_);
    if (!out.empty() && out.back() == '\r') out.pop_back();
    pos_ = nl == std::string::npos ? data_.size() : nl + 1;
    ++line_;
    return true;
  }
  // Next line that is not blank (after removing a `comment` suffix if comment != 0), split into tokens.
  bool tokens(std::vector<std::string>& out, char comment = 0) {
    std::string s;
    while (line(s)) {
      if (comment) s = s.substr(0, s.find(comment));
      out = split_ws(s);
      if (!out.empty()) return true;
    }
    return false;
  }
  // Pointer to the next n bytes (advancing past them), or nullptr if fewer remain.
  const char* take(std::size_t n) {
    if (remaining() < n) return nullptr;
    const char* p = data_.data() + pos_;
    pos_ += n;
    return p;
  }
  // Next whitespace-separated token, crossing lines; false at the end.
  bool word(std::string& out) {
    while (!at_end() && is_space(data_[pos_])) ++pos_;
    if (at_end()) return false;
    const std::size_t start = pos_;
    while (!at_end() && !is_space(data_[pos_])) ++pos_;
    out.assign(data_, start, pos_ - start);
    return true;
  }

 private:
  const std::string& data_;
  std::size_t pos_ = 0;
  int line_ = 0;
};

// Byte-order independent decoding and encoding of n-byte unsigned integers.
std::uint64_t load_uint(const char* p, int n, bool big_endian) {
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | static_cast<unsigned char>(p[big_endian ? i : n - 1 - i]);
  return v;
}
std::int32_t load_i32(const char* p, bool big) { return static_cast<std::int32_t>(load_uint(p, 4, big)); }
float load_f32(const char* p, bool big) {
  const auto u = static_cast<std::uint32_t>(load_uint(p, 4, big));
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
double load_f64(const char* p, bool big) {
  const std::uint64_t u = load_uint(p, 8, big);
  double d;
  std::memcpy(&d, &u, 8);
  return d;
}

class LeBuffer {  // little-endian binary output
 public:
  void u(std::uint64_t v, int n) {
    for (int i = 0; i < n; ++i) bytes_.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  }
  void i32(std::int32_t v) { u(static_cast<std::uint32_t>(v), 4); }
  void f32(float f) {
    std::uint32_t b;
    std::memcpy(&b, &f, 4);
    u(b, 4);
  }
  void f64(double d) {
    std::uint64_t b;
    std::memcpy(&b, &d, 8);
    u(b, 8);
  }
  void text(const std::string& s) { bytes_ += s; }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

// Vertices and triangles as they are read; polygons (indices already checked) are fan-triangulated.
struct Soup {
  std::vector<Vec3> V;
  std::vector<std::array<int, 3>> F;

  void add_polygon(const std::vector<long long>& poly) {
    for (std::size_t k = 1; k + 1 < poly.size(); ++k)
      F.push_back({static_cast<int>(poly[0]), static_cast<int>(poly[k]), static_cast<int>(poly[k + 1])});
  }
  TriMesh finish(const std::string& path) const {
    if (F.empty()) fail(path, "file has no faces");
    TriMesh m;
    m.V.resize(static_cast<Index>(V.size()), 3);
    for (std::size_t i = 0; i < V.size(); ++i) m.V.row(static_cast<Index>(i)) = V[i].transpose();
    m.F.resize(static_cast<Index>(F.size()), 3);
    for (std::size_t i = 0; i < F.size(); ++i)
      for (int c = 0; c < 3; ++c) m.F(static_cast<Index>(i), c) = F[i][c];
    return m;
  }
};

// Checks a polygon's indices; `where` prefixes the message ("face 12" or "line 7: face 3").
void check_polygon(const std::string& path, const std::string& where, const std::vector<long long>& poly,
                   std::size_t num_vertices) {
  if (poly.size() < 3) fail(path, where + " has " + str(static_cast<long long>(poly.size())) + " vertices (need 3 or more)");
  for (const long long i : poly) {
    if (i < 0 || i >= static_cast<long long>(num_vertices)) {
      fail(path, where + ": vertex index " + str(i) + " out of range (file has " +
                     str(static_cast<long long>(num_vertices)) + " vertices)");
    }
  }
}

// ---- OBJ ---------------------------------------------------------------------------------------------

TriMesh read_obj_mesh(const std::string& path) {
  const ObjData d = read_obj(path);
  Soup s;
  s.V = d.vertices;
  for (std::size_t f = 0; f < d.faces.size(); ++f)
    s.add_polygon(std::vector<long long>(d.faces[f].begin(), d.faces[f].end()));
  if (s.F.empty()) fail(path, "file has no faces (only vertices or lines)");
  return s.finish(path);
}

// ---- OFF ---------------------------------------------------------------------------------------------

TriMesh read_off(const std::string& path, const std::string& data) {
  Cursor c(data);
  std::vector<std::string> t;
  auto at = [&](const std::string& msg) { fail(path, "line " + str(c.line_number()) + ": " + msg); };
  if (!c.tokens(t, '#')) fail(path, "empty file (expected an OFF header)");
  std::size_t first = 0;  // index of the vertex count in t
  double number = 0;
  if (!parse_double(t[0], number)) {  // a header keyword (it is optional)
    const std::string h = t[0];
    const bool known = h == "OFF" || h == "COFF" || h == "NOFF" || h == "CNOFF" || h == "NCOFF" ||
                       h == "STOFF" || h == "STCOFF" || h == "STNOFF" || h == "STCNOFF";
    if (!known) at("unsupported OFF header '" + h + "' (need OFF, COFF, NOFF, CNOFF or STOFF in 3D)");
    if (t.size() > 1 && t[1] == "BINARY") at("binary OFF is not supported");
    if (t.size() > 1) first = 1;  // counts on the header line
    else if (!c.tokens(t, '#')) fail(path, "unexpected end of file (expected vertex and face counts)");
  }
  if (t.size() < first + 2) at("expected vertex and face counts");
  long long nv = 0, nf = 0;
  if (!parse_long(t[first], nv) || !parse_long(t[first + 1], nf) || nv < 0 || nf < 0 || nv > INT32_MAX ||
      nf > INT32_MAX) {
    at("bad vertex/face counts '" + t[first] + " " + t[first + 1] + "'");
  }
  Soup s;
  s.V.reserve(static_cast<std::size_t>(std::min<long long>(nv, static_cast<long long>(data.size()) / 6 + 1)));
  for (long long v = 0; v < nv; ++v) {
    if (!c.tokens(t, '#')) fail(path, "unexpected end of file (read " + str(v) + " of " + str(nv) + " vertices)");
    if (t.size() < 3) at("expected 3 coordinates");
    Vec3 p;
    for (int k = 0; k < 3; ++k)
      if (!parse_double(t[k], p[k])) at("coordinate '" + t[k] + "' is not a number");
    if (!finite3(p)) at("vertex " + str(v) + " has a non-finite coordinate");
    s.V.push_back(p);
  }
  std::vector<long long> poly;
  for (long long f = 0; f < nf; ++f) {
    if (!c.tokens(t, '#')) fail(path, "unexpected end of file (read " + str(f) + " of " + str(nf) + " faces)");
    long long n = 0;
    if (!parse_long(t[0], n) || n < 0) at("face " + str(f) + ": bad vertex count '" + t[0] + "'");
    const std::string where = "line " + str(c.line_number()) + ": face " + str(f);
    if (static_cast<long long>(t.size()) < n + 1) fail(path, where + ": expected " + str(n) + " vertex indices");
    poly.resize(static_cast<std::size_t>(n));
    for (long long k = 0; k < n; ++k)
      if (!parse_long(t[static_cast<std::size_t>(k + 1)], poly[static_cast<std::size_t>(k)]))
        fail(path, where + ": '" + t[static_cast<std::size_t>(k + 1)] + "' is not a vertex index");
    check_polygon(path, where, poly, s.V.size());
    s.add_polygon(poly);
  }
  return s.finish(path);
}

// ---- PLY ---------------------------------------------------------------------------------------------

enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };

bool ply_type(const std::string& name, PlyType& t) {
  static const std::pair<const char*, PlyType> table[] = {
      {"char", PlyType::I8},    {"int8", PlyType::I8},    {"uchar", PlyType::U8},  {"uint8", PlyType::U8},
      {"short", PlyType::I16},  {"int16", PlyType::I16},  {"ushort", PlyType::U16}, {"uint16", PlyType::U16},
      {"int", PlyType::I32},    {"int32", PlyType::I32},  {"uint", PlyType::U32},  {"uint32", PlyType::U32},
      {"float", PlyType::F32},  {"float32", PlyType::F32}, {"double", PlyType::F64}, {"float64", PlyType::F64}};
  for (const auto& [n, ty] : table)
    if (name == n) {
      t = ty;
      return true;
    }
  return false;
}

int ply_size(PlyType t) {
  switch (t) {
    case PlyType::I8: case PlyType::U8: return 1;
    case PlyType::I16: case PlyType::U16: return 2;
    case PlyType::I32: case PlyType::U32: case PlyType::F32: return 4;
    case PlyType::F64: return 8;
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::U8, type = PlyType::F32;
};
struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> props;
};

// Reads the scalars of a PLY body, ascii tokens or binary values.
class PlyBody {
 public:
  enum class Mode { Ascii, LittleEndian, BigEndian };
  enum class Status { Ok, End, NotANumber };
  PlyBody(Cursor& c, Mode m) : c_(c), mode_(m) {}
  const std::string& token() const { return token_; }  // the last ascii token
  Status next(PlyType t, double& v) {
    if (mode_ == Mode::Ascii) {
      if (!c_.word(token_)) return Status::End;
      return parse_double(token_, v) ? Status::Ok : Status::NotANumber;
    }
    const int n = ply_size(t);
    const char* p = c_.take(static_cast<std::size_t>(n));
    if (!p) return Status::End;
    const bool big = mode_ == Mode::BigEndian;
    const std::uint64_t u = load_uint(p, n, big);
    switch (t) {
      case PlyType::I8: v = static_cast<std::int8_t>(u); break;
      case PlyType::I16: v = static_cast<std::int16_t>(u); break;
      case PlyType::I32: v = static_cast<std::int32_t>(u); break;
      case PlyType::U8: case PlyType::U16: case PlyType::U32: v = static_cast<double>(u); break;
      case PlyType::F32: v = load_f32(p, big); break;
      case PlyType::F64: v = load_f64(p, big); break;
    }
    return Status::Ok;
  }

 private:
  Cursor& c_;
  Mode mode_;
  std::string token_;
};

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

TriMesh read_ply(const std::string& path, const std::string& data) {
  Cursor c(data);
  std::string line;
  auto hfail = [&](const std::string& msg) { fail(path, "header line " + str(c.line_number()) + ": " + msg); };
  if (!c.line(line) || line != "ply") fail(path, "not a PLY file (first line must be 'ply')");
  PlyBody::Mode mode = PlyBody::Mode::Ascii;
  bool have_format = false, have_end = false;
  std::vector<PlyElement> elements;
  while (c.line(line)) {
    const std::vector<std::string> t = split_ws(line);
    if (t.empty()) continue;
    const std::string& key = t[0];
    if (key == "comment" || key == "obj_info") continue;
    if (key == "end_header") {
      have_end = true;
      break;
    }
    if (key == "format") {
      if (t.size() != 3) hfail("expected 'format ascii|binary_little_endian|binary_big_endian 1.0'");
      if (t[1] == "ascii") mode = PlyBody::Mode::Ascii;
      else if (t[1] == "binary_little_endian") mode = PlyBody::Mode::LittleEndian;
      else if (t[1] == "binary_big_endian") mode = PlyBody::Mode::BigEndian;
      else hfail("unknown format '" + t[1] + "'");
      if (t[2] != "1.0") hfail("unsupported PLY version '" + t[2] + "' (need 1.0)");
      have_format = true;
    } else if (key == "element") {
      long long n = 0;
      if (t.size() != 3 || !parse_long(t[2], n) || n < 0 || n > INT32_MAX) hfail("expected 'element NAME COUNT'");
      elements.push_back({t[1], n, {}});
    } else if (key == "property") {
      if (elements.empty()) hfail("property before any element");
      PlyProperty p;
      if (t.size() == 5 && t[1] == "list") {
        p.is_list = true;
        if (!ply_type(t[2], p.count_type)) hfail("unknown type '" + t[2] + "'");
        if (!ply_type(t[3], p.type)) hfail("unknown type '" + t[3] + "'");
        if (p.count_type == PlyType::F32 || p.count_type == PlyType::F64) hfail("list count type must be an integer type");
        p.name = t[4];
      } else if (t.size() == 3 && t[1] != "list") {
        if (!ply_type(t[1], p.type)) hfail("unknown type '" + t[1] + "'");
        p.name = t[2];
      } else {
        hfail("expected 'property TYPE NAME' or 'property list COUNT_TYPE TYPE NAME'");
      }
      elements.back().props.push_back(p);
    } else {
      hfail("unknown header keyword '" + key + "'");
    }
  }
  if (!have_end) fail(path, "PLY header has no 'end_header'");
  if (!have_format) fail(path, "PLY header has no 'format' line");

  // Which properties matter: vertex x/y/z (scalars) and the face index list.
  int vx = -1, fx = -1;  // element indices
  std::array<int, 3> xyz = {-1, -1, -1};
  int list_prop = -1;
  for (std::size_t e = 0; e < elements.size(); ++e) {
    const PlyElement& el = elements[e];
    if (el.name == "vertex") {
      vx = static_cast<int>(e);
      for (std::size_t p = 0; p < el.props.size(); ++p)
        for (int k = 0; k < 3; ++k)
          if (el.props[p].name == std::string(1, static_cast<char>('x' + k))) {
            if (el.props[p].is_list) fail(path, "vertex property '" + el.props[p].name + "' is a list");
            xyz[static_cast<std::size_t>(k)] = static_cast<int>(p);
          }
    } else if (el.name == "face") {
      fx = static_cast<int>(e);
      for (std::size_t p = 0; p < el.props.size(); ++p)
        if (el.props[p].is_list && (el.props[p].name == "vertex_indices" || el.props[p].name == "vertex_index"))
          list_prop = static_cast<int>(p);
    }
  }
  if (vx < 0) fail(path, "PLY header has no 'vertex' element");
  for (int k = 0; k < 3; ++k)
    if (xyz[static_cast<std::size_t>(k)] < 0) fail(path, std::string("vertex element has no property '") + static_cast<char>('x' + k) + "'");
  if (fx < 0) fail(path, "PLY header has no 'face' element");
  if (list_prop < 0) fail(path, "face element has no list property 'vertex_indices' (or 'vertex_index')");

  Soup s;
  std::vector<std::vector<long long>> polys;
  PlyBody body(c, mode);
  const bool binary = mode != PlyBody::Mode::Ascii;
  for (std::size_t e = 0; e < elements.size(); ++e) {
    const PlyElement& el = elements[e];
    const bool is_v = static_cast<int>(e) == vx, is_f = static_cast<int>(e) == fx;
    const long long cap = static_cast<long long>(c.remaining()) + 1;
    if (is_v) s.V.reserve(static_cast<std::size_t>(std::min(el.count, cap)));
    if (is_f) polys.reserve(static_cast<std::size_t>(std::min(el.count, cap)));
    for (long long i = 0; i < el.count; ++i) {
      auto where = [&] { return el.name + " " + str(i); };  // built only for a message
      auto get = [&](PlyType ty) {
        double v = 0;
        const PlyBody::Status st = body.next(ty, v);
        if (st == PlyBody::Status::End) {
          if (binary) fail(path, "truncated binary PLY (file ends in " + where() + " of " + str(el.count) + ")");
          fail(path, where() + ": unexpected end of file");
        }
        if (st == PlyBody::Status::NotANumber) fail(path, where() + ": '" + body.token() + "' is not a number");
        return v;
      };
      Vec3 p = Vec3::Zero();
      std::vector<long long> poly;
      for (std::size_t q = 0; q < el.props.size(); ++q) {
        const PlyProperty& pr = el.props[q];
        if (!pr.is_list) {
          const double v = get(pr.type);
          if (is_v)
            for (int k = 0; k < 3; ++k)
              if (xyz[static_cast<std::size_t>(k)] == static_cast<int>(q)) p[k] = v;
          continue;
        }
        const double n = get(pr.count_type);
        if (n < 0 || n != std::floor(n)) fail(path, where() + ": bad list length " + num(n));
        const bool keep = is_f && static_cast<int>(q) == list_prop;
        for (long long k = 0; k < static_cast<long long>(n); ++k) {
          const double v = get(pr.type);
          if (!keep) continue;
          if (v != std::floor(v) || std::fabs(v) > 2e9) fail(path, where() + ": vertex index " + num(v) + " is not an integer index");
          poly.push_back(static_cast<long long>(v));
        }
      }
      if (is_v) {
        if (!finite3(p)) fail(path, where() + " has a non-finite coordinate");
        s.V.push_back(p);
      }
      if (is_f) polys.push_back(std::move(poly));
    }
  }
  for (std::size_t f = 0; f < polys.size(); ++f) {
    check_polygon(path, "face " + str(static_cast<long long>(f)), polys[f], s.V.size());
    s.add_polygon(polys[f]);
  }
  return s.finish(path);
}

// ---- STL ---------------------------------------------------------------------------------------------

// Welds bit-identical corner positions (-0 and +0 count as equal) in first-occurrence order.
TriMesh weld_corners(const std::string& path, const std::vector<Vec3>& corners) {
  Soup s;
  std::map<std::array<double, 3>, int> index;
  std::vector<long long> tri(3);
  for (std::size_t i = 0; i < corners.size(); i += 3) {
    for (std::size_t k = 0; k < 3; ++k) {
      const Vec3& p = corners[i + k];
      const auto [it, inserted] = index.emplace(std::array<double, 3>{p.x(), p.y(), p.z()}, static_cast<int>(s.V.size()));
      if (inserted) s.V.push_back(p);
      tri[k] = it->second;
    }
    s.add_polygon(tri);
  }
  return s.finish(path);
}

TriMesh read_stl_binary(const std::string& path, const std::string& data) {
  const std::uint64_t n = load_uint(data.data() + 80, 4, false);
  std::vector<Vec3> corners;
  corners.reserve(static_cast<std::size_t>(3 * n));
  for (std::uint64_t f = 0; f < n; ++f) {
    const char* p = data.data() + 84 + 50 * f + 12;  // skip the normal
    for (int k = 0; k < 3; ++k) {
      const Vec3 x(load_f32(p + 12 * k, false), load_f32(p + 12 * k + 4, false), load_f32(p + 12 * k + 8, false));
      if (!finite3(x)) fail(path, "facet " + str(static_cast<long long>(f)) + " has a non-finite coordinate");
      corners.push_back(x);
    }
  }
  return weld_corners(path, corners);
}

TriMesh read_stl_ascii(const std::string& path, const std::string& data) {
  enum class S { Outside, Solid, Facet, Loop, LoopDone };
  S state = S::Outside;
  Cursor c(data);
  std::vector<std::string> t;
  std::vector<Vec3> corners;
  int in_loop = 0;
  long long facet = 0;
  bool any_solid = false;
  auto at = [&](const std::string& msg) { fail(path, "line " + str(c.line_number()) + ": " + msg); };
  auto expect = [&](const char* what) { at("unexpected '" + t[0] + "' (expected " + what + ")"); };
  while (c.tokens(t)) {
    const std::string& k = t[0];
    switch (state) {
      case S::Outside:
        if (k != "solid") expect("'solid'");
        state = S::Solid;
        any_solid = true;
        break;
      case S::Solid:
        if (k == "endsolid") state = S::Outside;
        else if (k == "facet") state = S::Facet;
        else expect("'facet' or 'endsolid'");
        break;
      case S::Facet:
        if (k != "outer" || t.size() != 2 || t[1] != "loop") expect("'outer loop'");
        state = S::Loop;
        in_loop = 0;
        break;
      case S::Loop:
        if (k == "vertex") {
          if (t.size() != 4) at("expected 'vertex x y z'");
          Vec3 p;
          for (int j = 0; j < 3; ++j)
            if (!parse_double(t[static_cast<std::size_t>(j + 1)], p[j])) at("coordinate '" + t[static_cast<std::size_t>(j + 1)] + "' is not a number");
          if (!finite3(p)) at("facet " + str(facet) + " has a non-finite coordinate");
          if (++in_loop <= 3) corners.push_back(p);
        } else if (k == "endloop") {
          if (in_loop != 3) at("facet " + str(facet) + " has " + str(in_loop) + " vertices (need 3)");
          state = S::LoopDone;
        } else {
          expect("'vertex' or 'endloop'");
        }
        break;
      case S::LoopDone:
        if (k != "endfacet") expect("'endfacet'");
        state = S::Solid;
        ++facet;
        break;
    }
  }
  if (!any_solid) fail(path, "empty file (expected 'solid')");
  if (state != S::Outside) fail(path, "unexpected end of file (missing 'endsolid')");
  return weld_corners(path, corners);
}

TriMesh read_stl(const std::string& path, const std::string& data) {
  const std::size_t size = data.size();
  if (size >= 84 && size == 84 + 50 * load_uint(data.data() + 80, 4, false)) return read_stl_binary(path, data);
  const std::size_t first = data.find_first_not_of(" \t\r\n");
  const bool text = data.find('\0') == std::string::npos;
  if (text && first != std::string::npos && data.compare(first, 5, "solid") == 0) return read_stl_ascii(path, data);
  if (size == 0) fail(path, "empty file");
  if (size < 84) fail(path, "truncated binary STL (file has " + str(static_cast<long long>(size)) + " bytes, the header needs 84)");
  fail(path, "truncated binary STL (expected " + str(static_cast<long long>(84 + 50 * load_uint(data.data() + 80, 4, false))) +
                 " bytes, file has " + str(static_cast<long long>(size)) + ")");
}

// ---- Gmsh MSH 2.2 ------------------------------------------------------------------------------------

// Nodes per element of the types we read (2) or skip (points and lines); 0 = unsupported.
int msh_nodes(long long type) {
  switch (type) {
    case 1: return 2;   // line
    case 2: return 3;   // triangle
    case 8: return 3;   // second-order line
    case 15: return 1;  // point
    case 26: return 4;  // third-order line
    case 27: return 5;
    case 28: return 6;
    default: return 0;
  }
}

TriMesh read_msh(const std::string& path, const std::string& data) {
  Cursor c(data);
  std::vector<std::string> t;
  auto at = [&](const std::string& msg) { fail(path, "line " + str(c.line_number()) + ": " + msg); };
  auto unsupported_type = [&](long long tag, long long type) {
    fail(path, "element " + str(tag) + ": unsupported element type " + str(type) +
                   " (only triangles (2) are read; points and lines are skipped)");
  };
  if (!c.tokens(t) || t[0] != "$MeshFormat") fail(path, "not a Gmsh file (expected $MeshFormat)");
  if (!c.tokens(t) || t.size() != 3) fail(path, "expected 'version file-type data-size' after $MeshFormat");
  double version = 0;
  long long file_type = -1, data_size = 0;
  if (!parse_double(t[0], version) || version != 2.2) fail(path, "unsupported MeshFormat " + t[0] + " (need 2.2)");
  if (!parse_long(t[1], file_type) || (file_type != 0 && file_type != 1)) fail(path, "bad MeshFormat file-type " + t[1] + " (need 0 or 1)");
  if (!parse_long(t[2], data_size) || data_size != 8) fail(path, "unsupported MeshFormat data-size " + t[2] + " (need 8)");
  const bool binary = file_type == 1;
  bool big = false;
  if (binary) {
    const char* one = c.take(4);
    if (!one) fail(path, "truncated binary MeshFormat (no endianness marker)");
    if (load_uint(one, 4, false) == 1) big = false;
    else if (load_uint(one, 4, true) == 1) big = true;
    else fail(path, "bad binary endianness marker (expected the int 1)");
  }
  auto expect_end = [&](const std::string& name) {
    std::string l;
    while (c.line(l)) {
      const auto tok = split_ws(l);
      if (tok.empty()) continue;
      if (tok.size() == 1 && tok[0] == "$End" + name) return;
      at("expected $End" + name);
    }
    fail(path, "unexpected end of file (expected $End" + name + ")");
  };
  expect_end("MeshFormat");

  std::vector<Vec3> V;
  std::unordered_map<long long, int> node_index;
  std::vector<std::array<long long, 3>> tris;  // node tags
  std::vector<long long> tri_tag;
  bool have_nodes = false;
  auto add_node = [&](long long tag, const Vec3& p) {
    if (!node_index.emplace(tag, static_cast<int>(V.size())).second) fail(path, "node tag " + str(tag) + " defined twice");
    if (!finite3(p)) fail(path, "node " + str(tag) + " (vertex " + str(static_cast<long long>(V.size())) + ") has a non-finite coordinate");
    V.push_back(p);
  };
  auto read_count = [&](const char* what) {
    long long n = 0;
    if (!c.tokens(t) || t.size() != 1 || !parse_long(t[0], n) || n < 0 || n > INT32_MAX) at(std::string("expected the number of ") + what);
    return n;
  };
  while (c.tokens(t)) {
    const std::string& sec = t[0];
    if (sec.empty() || sec[0] != '$' || t.size() != 1) at("unexpected '" + sec + "' (expected a $Section)");
    if (sec == "$Nodes") {
      if (have_nodes) at("second $Nodes section");
      have_nodes = true;
      const long long n = read_count("nodes");
      V.reserve(static_cast<std::size_t>(std::min<long long>(n, static_cast<long long>(c.remaining()) / 4 + 1)));
      for (long long i = 0; i < n; ++i) {
        if (binary) {
          const char* p = c.take(28);
          if (!p) fail(path, "truncated binary $Nodes (file ends at node " + str(i) + " of " + str(n) + ")");
          add_node(load_i32(p, big), Vec3(load_f64(p + 4, big), load_f64(p + 12, big), load_f64(p + 20, big)));
          continue;
        }
        if (!c.tokens(t)) fail(path, "unexpected end of file in $Nodes (read " + str(i) + " of " + str(n) + " nodes)");
        long long tag = 0;
        Vec3 p;
        if (t.size() != 4 || !parse_long(t[0], tag)) at("expected 'node-tag x y z'");
        for (int k = 0; k < 3; ++k)
          if (!parse_double(t[static_cast<std::size_t>(k + 1)], p[k])) at("coordinate '" + t[static_cast<std::size_t>(k + 1)] + "' is not a number");
        add_node(tag, p);
      }
      expect_end("Nodes");
    } else if (sec == "$Elements") {
      const long long m = read_count("elements");
      auto keep = [&](long long tag, long long type, const std::vector<long long>& nodes) {
        if (type == 2) {
          tris.push_back({nodes[0], nodes[1], nodes[2]});
          tri_tag.push_back(tag);
        }
      };
      std::vector<long long> nodes;
      if (binary) {
        long long done = 0;
        while (done < m) {
          const char* h = c.take(12);
          if (!h) fail(path, "truncated binary $Elements (file ends after " + str(done) + " of " + str(m) + " elements)");
          const long long type = load_i32(h, big), count = load_i32(h + 4, big), ntags = load_i32(h + 8, big);
          if (count <= 0 || count > m - done || ntags < 0 || ntags > 1000)
            fail(path, "bad binary element block header (type " + str(type) + ", count " + str(count) + ", tags " + str(ntags) + ")");
          const int nn = msh_nodes(type);
          const std::size_t rec = static_cast<std::size_t>(4 * (1 + ntags + nn));
          for (long long e = 0; e < count; ++e, ++done) {
            const char* p = c.take(rec);
            if (!p) fail(path, "truncated binary $Elements (file ends after " + str(done) + " of " + str(m) + " elements)");
            if (nn == 0) unsupported_type(load_i32(p, big), type);
            nodes.resize(static_cast<std::size_t>(nn));
            for (int k = 0; k < nn; ++k) nodes[static_cast<std::size_t>(k)] = load_i32(p + 4 * (1 + ntags + k), big);
            keep(load_i32(p, big), type, nodes);
          }
        }
      } else {
        for (long long e = 0; e < m; ++e) {
          if (!c.tokens(t)) fail(path, "unexpected end of file in $Elements (read " + str(e) + " of " + str(m) + " elements)");
          long long tag = 0, type = 0, ntags = 0;
          if (t.size() < 3 || !parse_long(t[0], tag) || !parse_long(t[1], type) || !parse_long(t[2], ntags) || ntags < 0)
            at("expected 'elm-number elm-type number-of-tags ...'");
          const int nn = msh_nodes(type);
          if (nn == 0) unsupported_type(tag, type);
          if (static_cast<long long>(t.size()) != 3 + ntags + nn)
            at("element " + str(tag) + ": expected " + str(ntags) + " tags and " + str(nn) + " node tags");
          nodes.resize(static_cast<std::size_t>(nn));
          for (int k = 0; k < nn; ++k)
            if (!parse_long(t[static_cast<std::size_t>(3 + ntags + k)], nodes[static_cast<std::size_t>(k)]))
              at("element " + str(tag) + ": bad node tag '" + t[static_cast<std::size_t>(3 + ntags + k)] + "'");
          keep(tag, type, nodes);
        }
      }
      expect_end("Elements");
    } else {
      std::string l;  // skip an unknown section (its body may be binary)
      bool closed = false;
      while (!closed && c.line(l)) {
        const auto tok = split_ws(l);
        closed = tok.size() == 1 && tok[0] == "$End" + sec.substr(1);
      }
      if (!closed) fail(path, "unexpected end of file (expected $End" + sec.substr(1) + ")");
    }
  }
  if (!have_nodes) fail(path, "no $Nodes section");
  Soup s;
  s.V = std::move(V);
  std::vector<long long> tri(3);
  for (std::size_t f = 0; f < tris.size(); ++f) {
    for (std::size_t k = 0; k < 3; ++k) {
      const auto it = node_index.find(tris[f][k]);
      if (it == node_index.end()) fail(path, "element " + str(tri_tag[f]) + ": node tag " + str(tris[f][k]) + " not defined in $Nodes");
      tri[k] = it->second;
    }
    s.add_polygon(tri);
  }
  return s.finish(path);
}

// ---- writers -----------------------------------------------------------------------------------------

// prefix, then a b c in their shortest exact decimal form (append_number), then a newline.
std::string fmt3(const char* prefix, double a, double b, double c) {
  std::string s(prefix);
  for (const double x : {a, b, c}) {
    append_number(s, x);
    s.push_back(' ');
  }
  s.back() = '\n';
  return s;
}

Vec3 face_normal(const TriMesh& m, Index f) {
  const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
  const Vec3 n = (b - a).cross(c - a);
  const double len = n.norm();
  return len > 0 ? Vec3(n / len) : Vec3::Zero();
}

std::string encode(const TriMesh& m, MeshFormat fmt) {
  const Index nv = m.V.rows(), nf = m.F.rows();
  std::ostringstream os;
  LeBuffer b;
  switch (fmt) {
    case MeshFormat::Obj:
      os << "# inflatable: " << nv << " vertices, " << nf << " triangles\n";
      for (Index v = 0; v < nv; ++v) os << fmt3("v ", m.V(v, 0), m.V(v, 1), m.V(v, 2));
      for (Index f = 0; f < nf; ++f) os << "f " << m.F(f, 0) + 1 << ' ' << m.F(f, 1) + 1 << ' ' << m.F(f, 2) + 1 << '\n';
      return os.str();
    case MeshFormat::Off:
      os << "OFF\n" << nv << ' ' << nf << " 0\n";
      for (Index v = 0; v < nv; ++v) os << fmt3("", m.V(v, 0), m.V(v, 1), m.V(v, 2));
      for (Index f = 0; f < nf; ++f) os << "3 " << m.F(f, 0) << ' ' << m.F(f, 1) << ' ' << m.F(f, 2) << '\n';
      return os.str();
    case MeshFormat::PlyAscii:
    case MeshFormat::PlyBinary: {
      const bool bin = fmt == MeshFormat::PlyBinary;
      os << "ply\nformat " << (bin ? "binary_little_endian" : "ascii") << " 1.0\ncomment units: mm\n"
         << "element vertex " << nv << "\nproperty double x\nproperty double y\nproperty double z\n"
         << "element face " << nf << "\nproperty list uchar int vertex_indices\nend_header\n";
      if (!bin) {
        for (Index v = 0; v < nv; ++v) os << fmt3("", m.V(v, 0), m.V(v, 1), m.V(v, 2));
        for (Index f = 0; f < nf; ++f) os << "3 " << m.F(f, 0) << ' ' << m.F(f, 1) << ' ' << m.F(f, 2) << '\n';
        return os.str();
      }
      b.text(os.str());
      for (Index v = 0; v < nv; ++v)
        for (int k = 0; k < 3; ++k) b.f64(m.V(v, k));
      for (Index f = 0; f < nf; ++f) {
        b.u(3, 1);
        for (int k = 0; k < 3; ++k) b.i32(m.F(f, k));
      }
      return b.bytes();
    }
    case MeshFormat::StlAscii:
      os << "solid inflatable\n";
      for (Index f = 0; f < nf; ++f) {
        const Vec3 n = face_normal(m, f);
        os << fmt3("facet normal ", n.x(), n.y(), n.z()) << "  outer loop\n";
        for (int k = 0; k < 3; ++k) os << fmt3("    vertex ", m.V(m.F(f, k), 0), m.V(m.F(f, k), 1), m.V(m.F(f, k), 2));
        os << "  endloop\nendfacet\n";
      }
      os << "endsolid inflatable\n";
      return os.str();
    case MeshFormat::StlBinary: {
      std::string header = "binary STL written by inflatable, units: mm";
      header.resize(80, ' ');
      b.text(header);
      b.u(static_cast<std::uint64_t>(nf), 4);
      for (Index f = 0; f < nf; ++f) {
        const Vec3 n = face_normal(m, f);
        for (int k = 0; k < 3; ++k) b.f32(static_cast<float>(n[k]));
        for (int k = 0; k < 3; ++k)
          for (int j = 0; j < 3; ++j) b.f32(static_cast<float>(m.V(m.F(f, k), j)));
        b.u(0, 2);
      }
      return b.bytes();
    }
    case MeshFormat::MshAscii:
      os << "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n" << nv << '\n';
      for (Index v = 0; v < nv; ++v) os << v + 1 << fmt3(" ", m.V(v, 0), m.V(v, 1), m.V(v, 2));
      os << "$EndNodes\n$Elements\n" << nf << '\n';
      for (Index f = 0; f < nf; ++f)
        os << f + 1 << " 2 2 1 1 " << m.F(f, 0) + 1 << ' ' << m.F(f, 1) + 1 << ' ' << m.F(f, 2) + 1 << '\n';
      os << "$EndElements\n";
      return os.str();
    case MeshFormat::MshBinary:
      b.text("$MeshFormat\n2.2 1 8\n");
      b.i32(1);
      b.text("\n$EndMeshFormat\n$Nodes\n" + std::to_string(nv) + "\n");
      for (Index v = 0; v < nv; ++v) {
        b.i32(static_cast<std::int32_t>(v + 1));
        for (int k = 0; k < 3; ++k) b.f64(m.V(v, k));
      }
      b.text("\n$EndNodes\n$Elements\n" + std::to_string(nf) + "\n");
      if (nf > 0) {
        b.i32(2);
        b.i32(static_cast<std::int32_t>(nf));
        b.i32(2);
      }
      for (Index f = 0; f < nf; ++f) {
        for (const std::int32_t x : {static_cast<std::int32_t>(f + 1), 1, 1}) b.i32(x);
        for (int k = 0; k < 3; ++k) b.i32(m.F(f, k) + 1);
      }
      b.text("\n$EndElements\n");
      return b.bytes();
  }
  throw_internal("write_mesh: unknown format");
}

bool is_binary(MeshFormat fmt) {
  return fmt == MeshFormat::PlyBinary || fmt == MeshFormat::StlBinary || fmt == MeshFormat::MshBinary;
}

}  // namespace

const char* format_name(MeshFormat fmt) {
  switch (fmt) {
    case MeshFormat::Obj: return "obj";
    case MeshFormat::Off: return "off";
    case MeshFormat::PlyAscii: return "ply-ascii";
    case MeshFormat::PlyBinary: return "ply-binary";
    case MeshFormat::StlAscii: return "stl-ascii";
    case MeshFormat::StlBinary: return "stl-binary";
    case MeshFormat::MshAscii: return "msh-ascii";
    case MeshFormat::MshBinary: return "msh-binary";
  }
  return "?";
}

MeshFormat format_from_path(const std::string& path, bool binary) {
  const std::size_t slash = path.find_last_of('/');
  const std::size_t dot = path.find_last_of('.');
  std::string ext = dot == std::string::npos || (slash != std::string::npos && dot < slash) ? "" : path.substr(dot);
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (ext == ".obj") return MeshFormat::Obj;
  if (ext == ".off") return MeshFormat::Off;
  if (ext == ".ply") return binary ? MeshFormat::PlyBinary : MeshFormat::PlyAscii;
  if (ext == ".stl") return binary ? MeshFormat::StlBinary : MeshFormat::StlAscii;
  if (ext == ".msh") return binary ? MeshFormat::MshBinary : MeshFormat::MshAscii;
  if (ext.empty()) fail(path, "no file extension to tell the mesh format (expected .obj, .off, .ply, .stl or .msh)");
  fail(path, "unknown mesh extension '" + ext + "' (expected .obj, .off, .ply, .stl or .msh)");
}

TriMesh read_mesh(const std::string& path) {
  const MeshFormat fmt = format_from_path(path);
  if (fmt == MeshFormat::Obj) return read_obj_mesh(path);
  const std::string data = read_all(path);
  switch (fmt) {
    case MeshFormat::Off: return read_off(path, data);
    case MeshFormat::PlyBinary: return read_ply(path, data);
    case MeshFormat::StlBinary: return read_stl(path, data);
    default: return read_msh(path, data);
  }
}

void write_mesh(const TriMesh& mesh, std::ostream& out, MeshFormat fmt) {
  const Index nv = mesh.V.rows();
  for (Index f = 0; f < mesh.F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (mesh.F(f, k) < 0 || mesh.F(f, k) >= nv)
        throw_internal("write_mesh: face " + std::to_string(f) + " has vertex index " + std::to_string(mesh.F(f, k)) +
                       " out of range (" + std::to_string(nv) + " vertices)");
  const std::string bytes = encode(mesh, fmt);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw Error(ErrorKind::Output, std::string("write_mesh: stream write failed (") + format_name(fmt) + ")");
}

void write_mesh(const TriMesh& mesh, const std::string& path, MeshFormat fmt) {
  AtomicFile file(path, is_binary(fmt));
  write_mesh(mesh, file.stream(), fmt);
  file.commit();
}

}  // namespace inflatable::mesh
