// InflationProblem: the inflation equilibrium of an InflatableSheet as a Newton problem, in
// nondimensional form (ALGORITHMS.md 1.6): variables x~ = x / L (L = bounding-box diagonal of the flat
// sheet) and energy E~ = E / (k A_sheet), so tolerances do not depend on the size of the design or the
// film. Fixed variables come from the boundary conditions.
#pragma once
#include <vector>

#include "inflatable/sheet/inflatable_sheet.hpp"
#include "inflatable/solve/newton.hpp"

namespace inflatable::simulate {

class InflationProblem : public solve::Problem {
 public:
  InflationProblem(const sheet::InflatableSheet& sheet, std::vector<Index> fixed_vars);
  double length_scale() const { return L_; }
  double energy_scale() const { return s_; }
  VecX to_scaled(const VecX& x) const { return x / L_; }
  VecX from_scaled(const VecX& xs) const { return xs * L_; }

  Index num_vars() const override { return sheet_.num_vars(); }
  void set_vars(const VecX& xs) override { x_ = xs * L_; }
  double energy() override { return s_ * sheet_.energy(x_).total(); }
  void gradient(VecX& g) override;
  const solve::SparsityPattern& hessian_pattern() override { return sheet_.hessian_pattern(); }
  void hessian(std::vector<double>& values) override;
  std::vector<Index> fixed_vars() const override { return fixed_; }
  void set_hessian_projection(bool project) override { project_ = project; }

 private:
  const sheet::InflatableSheet& sheet_;
  std::vector<Index> fixed_;
  double L_ = 1, s_ = 1;
  VecX x_;
  bool project_ = false;
};

}  // namespace inflatable::simulate
