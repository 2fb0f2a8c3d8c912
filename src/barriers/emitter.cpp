// The row emitter (storage, the velocity/torque row rules, the M⁻¹ map) and the per-step loop
// over the planned rows.
#include <cmath>
#include <algorithm>
#include <cstring>

#include "terms.hpp"

namespace semsafe::barriers {

void RowEmitter::configure(RowPlan& plan, int max_semantic_rows, int n, FilterLevel level, const BarrierParams* params) {
  names_ = std::move(plan.names);
  plan.names.clear();
  first_semantic_name_ = static_cast<int>(names_.size());
  max_semantic_rows_ = max_semantic_rows;
  for (int k = 0; k < max_semantic_rows; ++k) {
    names_.emplace_back();
    names_.back().reserve(96);  // filled per step by assign() within this capacity
  }
  const int m = static_cast<int>(plan.specs.size()) + max_semantic_rows;
  rows_ = RowSet(m, n);
  to_map_.assign(static_cast<std::size_t>(m), 0);
  grad_ = Eigen::VectorXd::Zero(n);
  n_ = n;
  level_ = level;
  params_ = params;
  semantic_rows_ = semantic_rows_dropped_ = 0;
}

void RowEmitter::begin(double period_s) noexcept {
  const double tau = params_ ? params_->velocity_tracking_time_s : 0.0;
  follow_ = level_ == FilterLevel::kVelocity && tau > 0.0 && period_s > 0.0 ? -std::expm1(-period_s / tau) : 1.0;
  rows_.clear();
  std::fill(to_map_.begin(), to_map_.end(), std::uint8_t{0});
  grad_.setZero();
  semantic_rows_ = semantic_rows_dropped_ = 0;
}

int RowEmitter::push_dynamic(BarrierCategory category, double h, const char* rule_name, const char* detail) noexcept {
  const int k = semantic_rows_;
  if (k >= max_semantic_rows_) {  // capacity exhausted: the rule is not enforced — say so
    ++semantic_rows_dropped_;
    return -1;
  }
  const int r = rows_.push(category, static_cast<std::uint32_t>(first_semantic_name_ + k), h);
  if (r < 0) return -1;
  ++semantic_rows_;
  std::string& nm = names_[static_cast<std::size_t>(first_semantic_name_ + k)];
  nm.assign(category_name(category));
  nm.push_back(' ');
  const std::size_t room = nm.capacity() > nm.size() ? nm.capacity() - nm.size() : 0;
  nm.append(rule_name, std::min(std::strlen(rule_name), room));
  const std::size_t room2 = nm.capacity() > nm.size() ? nm.capacity() - nm.size() : 0;
  nm.append(detail, std::min(std::strlen(detail), room2));
  return r;
}

// Rows [r, r + len) of arm a's columns: A ← G M⁻¹ in place, b += (G M⁻¹) nle − G q̈_corr. Row by
// row with every operand in registers; the loop over rows vectorises (each column of A is
// contiguous). D = dof at compile time (0: run-time dof).
template <int D>
void RowEmitter::map_block(const ArmContext& a, int r, int len) noexcept {
  const int dof = D > 0 ? D : a.dof;
  constexpr int kCap = D > 0 ? D : 64;
  double Mi[kCap][kCap], nle[kCap], qc[kCap];
  double* col[kCap];
  for (int k = 0; k < dof; ++k) {
    for (int c = 0; c < dof; ++c) Mi[k][c] = a.Minv(k, c);
    nle[k] = a.data->nle[k];
    qc[k] = a.qdd_corr[k];
    col[k] = rows_.A.data() + (a.offset + k) * rows_.A.outerStride() + r;
  }
  double* bb = rows_.b.data() + r;
  for (int i = 0; i < len; ++i) {
    double g[kCap];
    double rhs = 0.0;
    for (int k = 0; k < dof; ++k) {
      g[k] = col[k][i];
      rhs -= g[k] * qc[k];
    }
    for (int c = 0; c < dof; ++c) {
      double acc = 0.0;
      for (int k = 0; k < dof; ++k) acc += g[k] * Mi[k][c];
      col[c][i] = acc;
      rhs += acc * nle[c];
    }
    // the declared model error's margin (ArmContext::robust_term) on the row's torque coefficients
    bb[i] += rhs + a.robust_term(col[0] + i, rows_.A.outerStride());
  }
}

void RowEmitter::map_torque_rows(const BarrierContext& ctx) noexcept {
  const int m = rows_.size;
  for (int r = 0; r < m;) {
    if (!to_map_[static_cast<std::size_t>(r)]) {
      ++r;
      continue;
    }
    int e = r;
    while (e < m && to_map_[static_cast<std::size_t>(e)]) to_map_[static_cast<std::size_t>(e++)] = 0;
    const int len = e - r;
    for (const ArmContext& a : ctx.arms) {
      switch (a.dof) {
        case 6: map_block<6>(a, r, len); break;
        case 7: map_block<7>(a, r, len); break;
        default: map_block<0>(a, r, len); break;
      }
    }
    r = e;
  }
}

bool build_planned_rows(BarrierContext& ctx, std::span<const RowSpec> plan, const Eigen::VectorXd& last_command, RowEmitter& out) noexcept {
  // the plan is C_lim rows first, then C_self and C_env: runs of one builder family
  std::size_t i = 0;
  while (i < plan.size()) {
    const bool limit = plan[i].category == BarrierCategory::kLimit;
    std::size_t j = i + 1;
    while (j < plan.size() && (plan[j].category == BarrierCategory::kLimit) == limit) ++j;
    const std::span<const RowSpec> run = plan.subspan(i, j - i);
    if (!(limit ? detail::build_limit_rows(ctx, run, last_command, out) : detail::build_collision_rows(ctx, run, out))) return false;
    i = j;
  }
  return true;
}

}  // namespace semsafe::barriers
