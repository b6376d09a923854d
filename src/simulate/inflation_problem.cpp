#include "inflatable/simulate/inflation_problem.hpp"

#include <algorithm>

namespace inflatable::simulate {

InflationProblem::InflationProblem(const sheet::InflatableSheet& sheet, std::vector<Index> fixed_vars)
    : sheet_(sheet), fixed_(std::move(fixed_vars)) {
  std::sort(fixed_.begin(), fixed_.end());
  fixed_.erase(std::unique(fixed_.begin(), fixed_.end()), fixed_.end());
  const MatX2& V = sheet.mesh().V;
  L_ = (V.colwise().maxCoeff() - V.colwise().minCoeff()).norm();
  s_ = 1.0 / (sheet.physics().stiffness() * sheet.rest_area());
  x_ = sheet.flat_state();
}

void InflationProblem::gradient(VecX& g) {
  sheet_.gradient(x_, g);
  g *= s_ * L_;
}

void InflationProblem::hessian(std::vector<double>& values) { sheet_.hessian(x_, values, s_ * L_ * L_, project_); }

}  // namespace inflatable::simulate
