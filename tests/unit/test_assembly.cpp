// Assembly helpers: element colouring, the spatial order, colour sorting, the block schedule, the phased
// parallel loop, the chunked reduction, and the sheet assembler's independence of the thread count.
#include <catch2/catch.hpp>
#include <omp.h>

#include <algorithm>
#include <numeric>
#include <random>
#include <stdexcept>
#include <vector>

#include "inflatable/core/parallel.hpp"
#include "inflatable/sheet/inflatable_sheet.hpp"
#include "inflatable/solve/assembly.hpp"
#include "../support/structured_sheets.hpp"
#include "../support/thread_count.hpp"

using namespace inflatable;

namespace {
using testing::ThreadCount;

// Points of an nx x ny grid, shuffled.
MatX2 shuffled_grid(int nx, int ny, unsigned seed) {
  std::vector<Vec2> p;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) p.emplace_back(i, j);
  std::shuffle(p.begin(), p.end(), std::mt19937(seed));
  MatX2 P(static_cast<Index>(p.size()), 2);
  for (std::size_t k = 0; k < p.size(); ++k) P.row(static_cast<Index>(k)) = p[k].transpose();
  return P;
}

double mean_step(const MatX2& P, const std::vector<Index>& order) {
  double s = 0;
  for (std::size_t k = 1; k < order.size(); ++k) s += (P.row(order[k]) - P.row(order[k - 1])).norm();
  return s / static_cast<double>(order.size() - 1);
}
}  // namespace

TEST_CASE("colour_elements: colours share no node and cover every element once", "[assembly]") {
  const sheet::SheetMesh m = testing::straight_channels(3, 2.0, 0.5, 6.0, 0.4, 3);
  std::vector<int> nodes;
  for (Index f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) nodes.push_back(m.F(f, k));
  const auto colours = solve::colour_elements(nodes, 3, m.num_vertices());
  std::vector<int> seen(static_cast<std::size_t>(m.num_faces()), 0);
  for (const auto& col : colours) {
    std::vector<char> used(static_cast<std::size_t>(m.num_vertices()), 0);
    for (Index e : col) {
      ++seen[static_cast<std::size_t>(e)];
      for (int k = 0; k < 3; ++k) {
        CHECK_FALSE(used[static_cast<std::size_t>(nodes[3 * e + k])]);
        used[static_cast<std::size_t>(nodes[3 * e + k])] = 1;
      }
    }
  }
  CHECK(std::all_of(seen.begin(), seen.end(), [](int c) { return c == 1; }));
}

TEST_CASE("spatial_order: a permutation that walks a shuffled grid in short steps", "[assembly]") {
  const MatX2 P = shuffled_grid(64, 40, 3);
  const std::vector<Index> order = solve::spatial_order(P);
  std::vector<Index> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  std::vector<Index> iota(sorted.size());
  std::iota(iota.begin(), iota.end(), Index(0));
  REQUIRE(sorted == iota);
  std::vector<Index> identity = iota;
  const double shuffled = mean_step(P, identity), spatial = mean_step(P, order);
  INFO("mean step: file order " << shuffled << ", spatial order " << spatial);
  // A Z-curve over a grid of spacing 1 steps by 1 mostly, with rare jumps between quadrants.
  CHECK(spatial < 2.0);
  CHECK(shuffled > 10.0);
  // Equal points keep their index order; an empty set is fine.
  MatX2 same = MatX2::Zero(5, 2);
  CHECK(solve::spatial_order(same) == std::vector<Index>{0, 1, 2, 3, 4});
  CHECK(solve::spatial_order(MatX2(0, 2)).empty());
}

TEST_CASE("sort_colours: every colour sorted by its smallest node, ties in their old order", "[assembly]") {
  // Elements of 2 node slots (-1 = absent): smallest nodes 7, 3, 3, 0, 5, 1.
  const std::vector<int> nodes{7, 9, 3, -1, 8, 3, 0, 4, 5, 6, 2, 1};
  std::vector<std::vector<Index>> colours{{4, 1, 2}, {0, 5, 3}};
  solve::sort_colours(colours, nodes, 2);
  CHECK(colours[0] == std::vector<Index>{1, 2, 4});
  CHECK(colours[1] == std::vector<Index>{3, 5, 0});
}

TEST_CASE("block_schedule: every element once, no shared node inside a phase, blocks swept in node order",
          "[assembly]") {
  const sheet::SheetMesh m = testing::straight_channels(6, 2.0, 0.5, 12.0, 0.15, 3);
  // Nodes numbered in the spatial order, as the sheet numbers them.
  const std::vector<Index> order = solve::spatial_order(m.V);
  std::vector<int> rank(order.size());
  for (std::size_t i = 0; i < order.size(); ++i) rank[static_cast<std::size_t>(order[i])] = static_cast<int>(i);
  std::vector<int> nodes;
  for (Index f = 0; f < m.num_faces(); ++f)
    for (int k = 0; k < 3; ++k) nodes.push_back(rank[static_cast<std::size_t>(m.F(f, k))]);
  nodes.insert(nodes.end(), {-1, -1, -1});  // an element without nodes is left out
  const Index ne = m.num_faces() + 1;
  INFO(m.num_faces() << " triangles");
  REQUIRE(m.num_faces() >= 4 * 1024);
  const TaskPhases phases = solve::block_schedule(nodes, 3, m.num_vertices(), 1024, 16);
  REQUIRE(phases.size() >= 2);
  // max(ne / 1024, min(8, ne / 128)) blocks, at most 16.
  CHECK(phases[0].size() == static_cast<std::size_t>(std::min<Index>(16, std::max<Index>(ne / 1024, 8))));
  std::vector<int> seen(static_cast<std::size_t>(ne), 0);
  std::size_t straddling = 0;
  for (std::size_t p = 0; p < phases.size(); ++p) {
    std::vector<int> owner(static_cast<std::size_t>(m.num_vertices()), -1);
    for (std::size_t t = 0; t < phases[p].size(); ++t) {
      int last_lo = -1;
      for (const Index e : phases[p][t]) {
        ++seen[static_cast<std::size_t>(e)];
        if (p > 0) ++straddling;
        const int lo = *std::min_element(&nodes[static_cast<std::size_t>(3 * e)], &nodes[static_cast<std::size_t>(3 * e + 3)]);
        CHECK(lo >= last_lo);  // each task in the order of the smallest node
        last_lo = lo;
        for (int k = 0; k < 3; ++k) {
          int& o = owner[static_cast<std::size_t>(nodes[static_cast<std::size_t>(3 * e + k)])];
          CHECK((o < 0 || o == static_cast<int>(t)));  // no node shared with another task of this phase
          o = static_cast<int>(t);
        }
      }
    }
  }
  for (Index e = 0; e + 1 < ne; ++e) CHECK(seen[static_cast<std::size_t>(e)] == 1);
  CHECK(seen.back() == 0);
  // The blocks are compact patches: on this narrow sheet, in blocks of about 600 triangles, 15 % of the
  // elements straddle two (3.7 % on bench-simulate's 400 000-DoF sheet); nearly all would in a random order.
  INFO(straddling << " of " << m.num_faces() << " elements straddle two blocks");
  CHECK(straddling < static_cast<std::size_t>(m.num_faces() / 5));
  // Fewer elements than one block: one task, nothing left over; no elements: no phases.
  const std::vector<int> two{0, 1, 2, 2, 3, 0};
  const TaskPhases small = solve::block_schedule(two, 3, 4);
  REQUIRE(small.size() == 1);
  CHECK(small[0] == std::vector<std::vector<Index>>{{0, 1}});
  CHECK(solve::block_schedule({}, 3, 4).empty());
}

TEST_CASE("parallel_for_phases: phases in order, items once and in task order, first exception rethrown",
          "[assembly]") {
  ThreadCount threads(2);
  const Index n = 3000;
  // Phase p has tasks of 100 items each; item i of phase p > 0 reads what phase p - 1 wrote at i - n, and each
  // task checks that its items run in its order.
  TaskPhases phases(3);
  for (Index i = 0; i < 3 * n; ++i) {
    auto& ph = phases[static_cast<std::size_t>(i / n)];
    if ((i % n) % 100 == 0) ph.emplace_back();
    ph.back().push_back(i);
  }
  std::reverse(phases[1].begin(), phases[1].end());
  std::vector<int> value(static_cast<std::size_t>(3 * n), 0), visits(value.size(), 0);
  std::vector<Index> last(static_cast<std::size_t>(3 * n / 100), -1);
  bool ordered = true;
  parallel_for_phases(phases, [&](Index i) {
    ++visits[static_cast<std::size_t>(i)];
    Index& l = last[static_cast<std::size_t>(i / 100)];
    if (l >= i) ordered = false;
    l = i;
    value[static_cast<std::size_t>(i)] = i < n ? 1 : value[static_cast<std::size_t>(i - n)] + 1;
  });
  CHECK(ordered);
  CHECK(std::all_of(visits.begin(), visits.end(), [](int v) { return v == 1; }));
  for (Index i = 0; i < 3 * n; ++i) CHECK(value[static_cast<std::size_t>(i)] == 1 + i / n);
  std::vector<int> after(static_cast<std::size_t>(n), 0);
  CHECK_THROWS_WITH(parallel_for_phases(phases,
                                        [&](Index i) {
                                          if (i == 17) throw std::runtime_error("item 17");
                                          if (i >= 2 * n) after[static_cast<std::size_t>(i - 2 * n)] = 1;
                                        }),
                    "item 17");
  CHECK(std::count(after.begin(), after.end(), 1) == 0);
  parallel_for_phases(TaskPhases{}, [](Index) {});
}

TEST_CASE("parallel_chunk_accumulate: fixed chunks, items once and in order, the same sums on any thread count",
          "[assembly]") {
  const Index n = 10007, chunk = 512;
  struct Acc {
    std::vector<Index> items;
    double sum = 0;
  };
  std::vector<std::vector<Acc>> runs;
  for (int t : {1, 2, 3}) {
    ThreadCount threads(t);
    runs.push_back(parallel_chunk_accumulate<Acc>(n, chunk, [](Index i, Acc& a) {
      a.items.push_back(i);
      a.sum += 1.0 / static_cast<double>(i + 1);  // not associative in floating point
    }));
  }
  REQUIRE(runs[0].size() == static_cast<std::size_t>((n + chunk - 1) / chunk));
  Index next = 0;
  for (const Acc& a : runs[0])
    for (Index i : a.items) CHECK(i == next++);
  CHECK(next == n);
  for (std::size_t r = 1; r < runs.size(); ++r) {
    REQUIRE(runs[r].size() == runs[0].size());
    for (std::size_t c = 0; c < runs[0].size(); ++c) {
      CHECK(runs[r][c].items == runs[0][c].items);
      CHECK(runs[r][c].sum == runs[0][c].sum);
    }
  }
  CHECK(parallel_chunk_accumulate<Acc>(0, chunk, [](Index, Acc&) {}).empty());
}

TEST_CASE("sheet assembly: energy, gradient and Hessian are bit-identical on one, two and three threads", "[assembly][sheet]") {
  const sheet::SheetMesh m = testing::straight_channels(3, 2.0, 0.6, 8.0, 0.3, 3);
  // Enough triangles for several blocks and straddling elements in the schedule (solve::block_schedule).
  REQUIRE(2 * m.num_faces() >= 1024);
  sheet::SheetPhysics ph;
  ph.pressure = 0.2;
  ph.compression_eps = 1e-4;
  ph.bending_stiffness = 0.01;
  sheet::InflatableSheet s(m, ph);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> U(-1, 1);
  VecX x = s.flat_state();
  for (Index i = 0; i < x.size(); ++i) x[i] += (i % 3 == 2 ? 0.4 : 0.05) * U(rng);
  auto evaluate = [&](int nthreads, VecX& g, std::vector<double>& h, std::vector<double>& hp, double& e) {
    ThreadCount threads(nthreads);
    e = s.energy(x).total();
    s.gradient(x, g);
    h.assign(static_cast<std::size_t>(s.hessian_pattern().nnz()), 0.0);
    hp = h;
    s.hessian(x, h);
    s.hessian(x, hp, 1.0, true);
  };
  VecX g1, g2, g3;
  std::vector<double> h1, h2, h3, hp1, hp2, hp3;
  double e1 = 0, e2 = 0, e3 = 0;
  evaluate(1, g1, h1, hp1, e1);
  evaluate(2, g2, h2, hp2, e2);
  evaluate(3, g3, h3, hp3, e3);
  CHECK(g1.norm() > 0);
  CHECK((g1 - g2).cwiseAbs().maxCoeff() == 0.0);
  CHECK((g1 - g3).cwiseAbs().maxCoeff() == 0.0);
  CHECK(h1 == h2);
  CHECK(h1 == h3);
  CHECK(hp1 == hp2);
  CHECK(hp1 == hp3);
  CHECK(e1 != 0.0);
  CHECK(e1 == e2);
  CHECK(e1 == e3);
}
