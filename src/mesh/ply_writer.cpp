#include "inflatable/mesh/ply_writer.hpp"

#include <cstdint>

#include "inflatable/core/error.hpp"

namespace inflatable::mesh {

namespace {
template <class T>
void put(std::ostream& o, T v) {
  o.write(reinterpret_cast<const char*>(&v), sizeof(T));  // x86-64 / aarch64: little endian
}
}  // namespace

void write_ply_binary(std::ostream& out, const MatX3& V, const MatX3i& F, const std::vector<PlyField>& vf,
                      const std::vector<PlyField>& ff, const std::string& comment) {
  for (const auto& f : vf)
    if (static_cast<Index>(f.values.size()) != V.rows()) throw_internal("PLY: vertex field " + f.name + " has the wrong size");
  for (const auto& f : ff)
    if (static_cast<Index>(f.values.size()) != F.rows()) throw_internal("PLY: face field " + f.name + " has the wrong size");
  out << "ply\nformat binary_little_endian 1.0\ncomment " << comment << "\n";
  out << "element vertex " << V.rows() << "\nproperty float x\nproperty float y\nproperty float z\n";
  for (const auto& f : vf) out << "property " << (f.as_uchar ? "uchar " : "float ") << f.name << "\n";
  out << "element face " << F.rows() << "\nproperty list uchar int vertex_indices\n";
  for (const auto& f : ff) out << "property " << (f.as_uchar ? "uchar " : "float ") << f.name << "\n";
  out << "end_header\n";
  for (Index v = 0; v < V.rows(); ++v) {
    for (int c = 0; c < 3; ++c) put<float>(out, static_cast<float>(V(v, c)));
    for (const auto& f : vf) {
      if (f.as_uchar)
        put<std::uint8_t>(out, static_cast<std::uint8_t>(f.values[v]));
      else
        put<float>(out, f.values[v]);
    }
  }
  for (Index i = 0; i < F.rows(); ++i) {
    put<std::uint8_t>(out, 3);
    for (int c = 0; c < 3; ++c) put<std::int32_t>(out, F(i, c));
    for (const auto& f : ff) {
      if (f.as_uchar)
        put<std::uint8_t>(out, static_cast<std::uint8_t>(f.values[i]));
      else
        put<float>(out, f.values[i]);
    }
  }
}

}  // namespace inflatable::mesh
