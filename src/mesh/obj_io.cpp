#include "inflatable/mesh/obj_io.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <ostream>
#include <sstream>

#include "inflatable/core/error.hpp"
#include "inflatable/core/text_writer.hpp"

namespace inflatable::mesh {
namespace {

std::vector<std::string> split_ws(const std::string& s) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r' || s[i] == '\f' || s[i] == '\v')) ++i;
    if (i >= s.size()) break;
    std::size_t j = i;
    while (j < s.size() && !(s[j] == ' ' || s[j] == '\t' || s[j] == '\r' || s[j] == '\f' || s[j] == '\v')) ++j;
    out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

bool parse_double(const std::string& tok, double& value) {
  if (tok.empty()) return false;
  errno = 0;
  char* end = nullptr;
  value = std::strtod(tok.c_str(), &end);
  if (end != tok.c_str() + tok.size()) return false;
  return std::isfinite(value);
}

bool parse_long(const std::string& tok, long& value) {
  if (tok.empty()) return false;
  errno = 0;
  char* end = nullptr;
  value = std::strtol(tok.c_str(), &end, 10);
  return end == tok.c_str() + tok.size() && errno == 0;
}

}  // namespace

ObjData read_obj(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(ErrorKind::Input, path + ": cannot open file");
  ObjData d;
  std::string group;
  std::string text;
  int lineno = 0;
  auto fail = [&](const std::string& msg) -> void {
    throw Error(ErrorKind::Input, path + ": line " + std::to_string(lineno) + ": " + msg);
  };
  // Resolves one index token (v, v/vt, v/vt/vn, v//vn). Positive indices are checked after the whole
  // file is read (against the final vertex count); negative ones are relative to the vertices so far.
  auto parse_index = [&](const std::string& tok) -> int {
    const std::string head = tok.substr(0, tok.find('/'));
    long k = 0;
    if (!parse_long(head, k)) fail("'" + tok + "' is not a vertex index");
    if (k == 0) fail("vertex index 0 is invalid (OBJ indices start at 1)");
    if (k < 0) {
      const long n = static_cast<long>(d.vertices.size());
      if (-k > n) {
        fail("relative index " + std::to_string(k) + " out of range (" + std::to_string(n) +
             " vertices defined so far)");
      }
      return static_cast<int>(n + k);
    }
    if (k > 2000000000L) fail("vertex index " + tok + " out of range");
    return static_cast<int>(k - 1);  // validated at the end
  };

  while (std::getline(in, text)) {
    ++lineno;
    const std::size_t hash = text.find('#');
    if (hash != std::string::npos) text.erase(hash);
    const std::vector<std::string> t = split_ws(text);
    if (t.empty()) continue;
    const std::string& key = t[0];
    if (key == "v") {
      if (t.size() < 4) fail("vertex has " + std::to_string(t.size() - 1) + " coordinates (need 3)");
      Vec3 p;
      for (int c = 0; c < 3; ++c) {
        if (!parse_double(t[c + 1], p[c])) fail("vertex coordinate '" + t[c + 1] + "' is not a finite number");
      }
      for (std::size_t c = 4; c < t.size(); ++c) {
        double tmp = 0;
        if (!parse_double(t[c], tmp)) fail("vertex value '" + t[c] + "' is not a finite number");
      }
      d.vertices.push_back(p);
      d.vertex_lines.push_back(lineno);
    } else if (key == "f") {
      if (t.size() < 4) fail("face has " + std::to_string(t.size() - 1) + " vertices (need 3 or more)");
      std::vector<int> f;
      f.reserve(t.size() - 1);
      for (std::size_t i = 1; i < t.size(); ++i) f.push_back(parse_index(t[i]));
      d.faces.push_back(std::move(f));
      d.face_groups.push_back(group);
      d.face_lines.push_back(lineno);
    } else if (key == "l") {
      if (t.size() < 3) fail("line element has " + std::to_string(t.size() - 1) + " vertices (need 2 or more)");
      std::vector<int> l;
      l.reserve(t.size() - 1);
      for (std::size_t i = 1; i < t.size(); ++i) l.push_back(parse_index(t[i]));
      d.lines.push_back(std::move(l));
      d.line_lines.push_back(lineno);
    } else if (key == "g" || key == "o") {
      group.clear();
      for (std::size_t i = 1; i < t.size(); ++i) {
        if (i > 1) group += ' ';
        group += t[i];
      }
    } else if (key == "vt" || key == "vn" || key == "vp" || key == "s" || key == "usemtl" ||
               key == "mtllib" || key == "p") {
      continue;
    } else {
      fail("unknown record '" + key + "'");
    }
  }
  if (in.bad()) throw Error(ErrorKind::Input, path + ": cannot open file");

  const int n = static_cast<int>(d.vertices.size());
  auto check = [&](const std::vector<int>& idx, int line) {
    for (const int i : idx) {
      if (i < 0 || i >= n) {
        throw Error(ErrorKind::Input, path + ": line " + std::to_string(line) + ": index " +
                                          std::to_string(i + 1) + " out of range (file has " +
                                          std::to_string(n) + " vertices)");
      }
    }
  };
  for (std::size_t f = 0; f < d.faces.size(); ++f) check(d.faces[f], d.face_lines[f]);
  for (std::size_t l = 0; l < d.lines.size(); ++l) check(d.lines[l], d.line_lines[l]);
  return d;
}

void write_obj(const ObjData& data, std::ostream& out) {
  TextWriter w(out);
  for (const Vec3& p : data.vertices) w << "v " << p.x() << ' ' << p.y() << ' ' << p.z() << '\n';
  std::string current;
  for (std::size_t f = 0; f < data.faces.size(); ++f) {
    const std::string& g = f < data.face_groups.size() ? data.face_groups[f] : std::string();
    if (g != current) {
      w << "g" << (g.empty() ? "" : " ") << g << '\n';
      current = g;
    }
    w << "f";
    for (const int i : data.faces[f]) w << ' ' << (i + 1);
    w << '\n';
  }
  for (const auto& l : data.lines) {
    w << "l";
    for (const int i : l) w << ' ' << (i + 1);
    w << '\n';
  }
  w.flush();
  if (!out) throw Error(ErrorKind::Output, "write_obj: stream write failed");
}

}  // namespace inflatable::mesh
