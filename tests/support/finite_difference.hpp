// Reusable central-difference checker for gradients and Hessians (header-only, Catch2 v2).
//
// check_gradient(f, x, g):  f: VecX -> double, g the analytic gradient at x.
// check_hessian(gfun, x, H): gfun: VecX -> VecX (the analytic gradient), H the analytic Hessian at x.
//
// Both compare the analytic derivative J with central differences J_h at several steps h = step * scale
// (default steps 1e-2, 1e-3, 1e-4, 1e-5; scale = FdOptions::scale, e.g. the element size) and REQUIRE:
//   * ||J||_max >= min_norm (guard: a derivative test of a zero derivative cannot fail);
//   * min_h rel_err(h) <= rel_tol, rel_err = ||J - J_h||_max / ||J||_max;
//   * for consecutive steps h_i > h_{i+1} whose smaller-step error is clearly above the round-off floor
//     (roundoff_margin * eps_machine * ||f(x)||_max / h), the error ratio err_i / err_{i+1} is at least
//     (h_i / h_{i+1})^2 / ratio_slack, i.e. the error shrinks like h^2 (truncation-dominated regime);
//   * if require_h2 is set, at least one such ratio was actually checked (use for non-polynomial
//     functions, where the truncation error cannot vanish).
// Set INFLATABLE_FD_VERBOSE=1 in the environment to print the errors and ratios.
#pragma once

#include <catch2/catch.hpp>

#include <Eigen/Core>
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

namespace inflatable::testing {

struct FdOptions {
  std::vector<double> steps{1e-2, 1e-3, 1e-4, 1e-5};
  double scale = 1.0;           // characteristic length multiplying the steps
  double rel_tol = 1e-6;        // required best relative error
  double min_norm = 1e-10;      // guard: ||J||_max must be at least this
  double ratio_slack = 10.0;    // accept ratios >= (h_i/h_{i+1})^2 / ratio_slack
  double roundoff_margin = 10.0; // error must exceed margin * round-off floor for the ratio to be checked
  bool require_h2 = false;      // demand at least one checked h^2 ratio
  std::string label = "fd";
};

struct FdReport {
  std::vector<double> h;
  std::vector<double> rel_err;
  std::vector<double> ratios;   // err_i / err_{i+1} for every consecutive pair
  std::vector<bool> ratio_checked;
  double analytic_norm = 0.0;
  double best_rel_err = 0.0;
  int h2_checks = 0;
};

inline bool fd_verbose() {
  const char* v = std::getenv("INFLATABLE_FD_VERBOSE");
  return v != nullptr && v[0] != '\0' && v[0] != '0';
}

// Core: fn: VecX -> VecX (m values), J analytic m x n Jacobian at x.
template <class Fn>
FdReport check_jacobian(Fn&& fn, const Eigen::VectorXd& x, const Eigen::MatrixXd& J, const FdOptions& opt) {
  FdReport rep;
  const Eigen::VectorXd f0 = fn(x);
  REQUIRE(J.rows() == f0.size());
  REQUIRE(J.cols() == x.size());
  REQUIRE(J.allFinite());
  rep.analytic_norm = J.cwiseAbs().maxCoeff();
  INFO(opt.label << ": analytic derivative max-norm " << rep.analytic_norm);
  REQUIRE(rep.analytic_norm >= opt.min_norm);  // a test of a zero derivative cannot fail
  const double fscale = std::max(f0.cwiseAbs().maxCoeff(), rep.analytic_norm * opt.scale);

  std::vector<double> floor_rel;
  for (double step : opt.steps) {
    const double h = step * opt.scale;
    Eigen::MatrixXd Jh(J.rows(), J.cols());
    Eigen::VectorXd xp = x, xm = x;
    for (Eigen::Index j = 0; j < x.size(); ++j) {
      xp[j] = x[j] + h;
      xm[j] = x[j] - h;
      Jh.col(j) = (fn(xp) - fn(xm)) / (2.0 * h);
      xp[j] = x[j];
      xm[j] = x[j];
    }
    rep.h.push_back(h);
    rep.rel_err.push_back((J - Jh).cwiseAbs().maxCoeff() / rep.analytic_norm);
    floor_rel.push_back(4.0 * DBL_EPSILON * fscale / h / rep.analytic_norm);
  }
  rep.best_rel_err = *std::min_element(rep.rel_err.begin(), rep.rel_err.end());

  bool ratios_ok = true;
  std::string bad;
  for (std::size_t i = 0; i + 1 < rep.h.size(); ++i) {
    const double ratio = rep.rel_err[i] / std::max(rep.rel_err[i + 1], 1e-300);
    rep.ratios.push_back(ratio);
    const bool checked = rep.rel_err[i + 1] > opt.roundoff_margin * floor_rel[i + 1];
    rep.ratio_checked.push_back(checked);
    if (checked) {
      ++rep.h2_checks;
      const double q = rep.h[i] / rep.h[i + 1];
      if (ratio < q * q / opt.ratio_slack) {
        ratios_ok = false;
        bad += " h=" + std::to_string(rep.h[i + 1]) + " ratio=" + std::to_string(ratio);
      }
    }
  }

  std::string table;
  for (std::size_t i = 0; i < rep.h.size(); ++i) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "  h=%.1e rel_err=%.3e floor=%.1e", rep.h[i], rep.rel_err[i], floor_rel[i]);
    table += buf;
    if (i > 0) {
      std::snprintf(buf, sizeof buf, " ratio=%.1f%s", rep.ratios[i - 1], rep.ratio_checked[i - 1] ? " (checked)" : "");
      table += buf;
    }
    table += "\n";
  }
  if (fd_verbose()) std::printf("[fd] %s |J|=%.3e\n%s", opt.label.c_str(), rep.analytic_norm, table.c_str());
  INFO(opt.label << "\n" << table);
  CHECK(rep.best_rel_err <= opt.rel_tol);
  INFO("ratios below h^2 behaviour:" << bad);
  CHECK(ratios_ok);
  if (opt.require_h2) CHECK(rep.h2_checks >= 1);
  return rep;
}

template <class F>
FdReport check_gradient(F&& f, const Eigen::VectorXd& x, const Eigen::VectorXd& grad, const FdOptions& opt) {
  auto wrapped = [&f](const Eigen::VectorXd& y) {
    Eigen::VectorXd v(1);
    v[0] = f(y);
    return v;
  };
  return check_jacobian(wrapped, x, Eigen::MatrixXd(grad.transpose()), opt);
}

template <class G>
FdReport check_hessian(G&& g, const Eigen::VectorXd& x, const Eigen::MatrixXd& hess, const FdOptions& opt) {
  INFO(opt.label << ": Hessian symmetry");
  CHECK((hess - hess.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * std::max(1.0, hess.cwiseAbs().maxCoeff()));
  auto wrapped = [&g](const Eigen::VectorXd& y) { return Eigen::VectorXd(g(y)); };
  return check_jacobian(wrapped, x, hess, opt);
}

}  // namespace inflatable::testing
