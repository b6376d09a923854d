// Benchmark of the sheet's element loops (not part of ctest; run through scripts/bench-assembly).
//   inflatable_bench_assembly SIMULATE_OUT_DIR [REPS]
// Rebuilds the two-sheet energy of a finished `inflatable simulate` run (sheet.obj, deployed.obj,
// deployed_bottom.obj and the physics of simulate.json) at its equilibrium and times the energy, the gradient,
// the Hessian and the projected Hessian: the best of 7 batches of REPS calls each (default 20), in ms per call,
// on the OpenMP threads of the environment (OMP_NUM_THREADS). Prints one line of key=value pairs.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "inflatable/core/parallel.hpp"
#include "inflatable/mesh/obj_io.hpp"
#include "inflatable/sheet/inflatable_sheet.hpp"
#include "inflatable/sheet/layout_io.hpp"

using namespace inflatable;

namespace {
double seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

template <class F>
double best_ms(int reps, F&& f) {
  double best = 1e300;
  for (int batch = 0; batch < 7; ++batch) {
    const double t = seconds();
    for (int i = 0; i < reps; ++i) f();
    best = std::min(best, (seconds() - t) / reps);
  }
  return 1e3 * best;
}
}  // namespace

int main(int argc, char** argv) try {
  if (argc < 2) {
    std::fprintf(stderr, "usage: inflatable_bench_assembly SIMULATE_OUT_DIR [REPS]\n");
    return 2;
  }
  const std::string dir = argv[1];
  const int reps = argc > 2 ? std::max(1, std::atoi(argv[2])) : 20;
  std::ifstream js(dir + "/simulate.json");
  if (!js) throw std::runtime_error(dir + "/simulate.json: cannot open file");
  const nlohmann::json j = nlohmann::json::parse(js);
  const auto& p = j.at("config").at("physics");
  sheet::SheetPhysics ph;
  ph.youngs_modulus = p.at("youngs_modulus_mpa").get<double>();
  ph.thickness = p.at("thickness_mm").get<double>();
  ph.pressure = p.at("pressure_mpa").get<double>();
  ph.tension_field = p.at("tension_field").get<bool>();
  ph.relax_eps = p.at("relaxed_stiffness_eps").get<double>();
  ph.wall_tension_field = p.at("wall_tension_field").get<bool>();
  ph.compression_eps = p.at("compression_stiffness").get<double>();
  ph.bending_stiffness = j.at("bending_stiffness_nmm").get<double>();

  const sheet::SheetMesh mesh = sheet::read_sheet_obj(dir + "/sheet.obj");
  const sheet::InflatableSheet sh(mesh, ph);
  const mesh::ObjData top = mesh::read_obj(dir + "/deployed.obj"), bottom = mesh::read_obj(dir + "/deployed_bottom.obj");
  if (static_cast<Index>(top.vertices.size()) != mesh.num_vertices() ||
      static_cast<Index>(bottom.vertices.size()) != mesh.num_vertices())
    throw std::runtime_error(dir + ": deployed meshes do not match sheet.obj");
  VecX x = sh.flat_state();
  for (Index v = 0; v < mesh.num_vertices(); ++v) {
    x.segment<3>(3 * sh.node(1, v)) = bottom.vertices[static_cast<std::size_t>(v)];
    x.segment<3>(3 * sh.node(0, v)) = top.vertices[static_cast<std::size_t>(v)];
  }

  VecX g;
  std::vector<double> h(static_cast<std::size_t>(sh.hessian_pattern().nnz()), 0.0);
  double e = 0;
  const double t_energy = best_ms(reps, [&] { e = sh.energy(x).total(); });
  const double t_gradient = best_ms(reps, [&] { sh.gradient(x, g); });
  const double t_hessian = best_ms(reps, [&] {
    std::fill(h.begin(), h.end(), 0.0);
    sh.hessian(x, h);
  });
  const double t_projected = best_ms(reps, [&] {
    std::fill(h.begin(), h.end(), 0.0);
    sh.hessian(x, h, 1.0, true);
  });
  std::printf("threads=%d dof=%ld energy_ms=%.3f gradient_ms=%.3f hessian_ms=%.3f projected_ms=%.3f energy_nmm=%.9g\n",
              num_threads(), static_cast<long>(sh.num_vars()), t_energy, t_gradient, t_hessian, t_projected, e);
  return 0;
} catch (const std::exception& ex) {
  std::fprintf(stderr, "inflatable_bench_assembly: %s\n", ex.what());
  return 1;
}
