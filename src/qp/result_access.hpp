#pragma once
// Internal: write access to semsafe::qp::Result for the solvers in src/qp (not installed).
#include "semsafe/qp.hpp"

namespace semsafe::qp {

struct ResultAccess {
  static void set_dims(Result& r, int n, int m) noexcept { r.n_ = n; r.m_ = m; }
  static Eigen::VectorXd& x(Result& r) noexcept { return r.x_; }
  static Eigen::VectorXd& y(Result& r) noexcept { return r.y_; }
  static Eigen::VectorXd& z(Result& r) noexcept { return r.z_; }
  static Eigen::VectorXd& slack(Result& r) noexcept { return r.slack_; }
  static Eigen::VectorXd& cert_y(Result& r) noexcept { return r.cert_y_; }
  static Eigen::VectorXd& cert_z(Result& r) noexcept { return r.cert_z_; }
  static double& cert_support(Result& r) noexcept { return r.cert_support_; }
  static std::vector<ActiveSide>& row_active(Result& r) noexcept { return r.row_active_; }
  static std::vector<ActiveSide>& bound_active(Result& r) noexcept { return r.bound_active_; }
};

// True when every entry is finite.
template <class Derived>
inline bool all_finite(const Eigen::DenseBase<Derived>& v) noexcept {
  return ((v.derived().array() - v.derived().array()) == 0.0).all();
}

// Limits: NaN is invalid; a lower limit of +∞ or an upper limit of −∞ is invalid.
inline bool valid_limits(double lo, double hi) noexcept {
  if (lo != lo || hi != hi) return false;
  if (lo == kInf || hi == -kInf) return false;
  return lo <= hi;
}

}  // namespace semsafe::qp
