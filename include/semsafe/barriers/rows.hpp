#pragma once
// Barrier rows: the linear constraints a safety filter hands to its QP.
//
// A row reads  a · u ≥ b  over the cell's stacked control u (joint velocities [rad/s] for the
// velocity filter, joint torques [N·m] for the torque filter), and carries the barrier value h it
// came from, its category and a name (pair ids) for diagnostics.
//
// Velocity level (eq 15, z = q, u = q̇):  ḣ = ∂h/∂q · q̇ ≥ −α(h).
// Torque level (HOCBF, eqs 17–18): h₂ = ḣ + α₁ h,  ḣ₂ = ḧ + α₁ ḣ ≥ −α₂ h₂, with
//   ḧ = ∂h/∂q · M⁻¹(Γ − c − g) + (d/dt ∂h/∂q) q̇,  so the row is linear in Γ.
// Class-K functions are linear, α(h) = γ h, with one γ (or γ₁, γ₂) per category.
// Equation numbers: docs/formulation.md.
//
// Distance barriers use the witness points p_A, p_B and normal n of geometry::distance:
//   ḣ = nᵀ(v_B(p_B) − v_A(p_A)),   ḧ ≈ nᵀ(a_B(p_B) − a_A(p_A)),  a = J q̈ + J̇q̇.
// The omitted term ṅᵀ(v_B − v_A) is the curvature of the distance; for a translation between
// convex sets it is ≥ 0 (the distance is convex in the relative translation), so dropping it makes
// the torque-level row conservative in that case.
#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

namespace semsafe {

enum class BarrierCategory : std::uint8_t { kLimit = 0, kSelf = 1, kEnvironment = 2, kSemantic = 3 };
inline constexpr int kNumBarrierCategories = 4;
const char* category_name(BarrierCategory c) noexcept;  // "C_lim", "C_self", "C_env", "C_sem"

// Linear class-K gains per category (units 1/s).
struct ClassK {
  double gamma = 5.0;    // velocity level: ḣ ≥ −γ h
  double gamma1 = 10.0;  // torque level: h₂ = ḣ + γ₁ h
  double gamma2 = 10.0;  // torque level: ḣ₂ ≥ −γ₂ h₂
};

// Preallocated storage for up to `capacity` rows over `n` controls. Filling rows allocates nothing.
struct RowSet {
  RowSet() = default;
  RowSet(int capacity, int n);

  int size = 0;
  Eigen::MatrixXd A;                     // capacity × n, column-major; rows 0..size−1 are live
  Eigen::VectorXd b;                     // capacity
  Eigen::VectorXd h;                     // barrier value of the row [m, rad or rad/s]
  std::vector<BarrierCategory> category;
  std::vector<std::uint32_t> name_id;    // index into the filter's row-name table
  // 1: the row enforces a conservative tightening beyond its rule (a stale scene's extra margin or
  // speed limit): the first thing a conflict relaxes, before any rule itself
  std::vector<std::uint8_t> tightened;

  int capacity() const noexcept { return static_cast<int>(b.size()); }
  void clear() noexcept { size = 0; }
  // Returns the index of a new row (zeroed unless zero_row is false: then the caller writes every
  // entry of A.row and b), or −1 when full.
  int push(BarrierCategory c, std::uint32_t name, double h_value, bool zero_row = true) noexcept {
    if (size >= capacity()) return -1;
    const int r = size++;
    if (zero_row) {
      double* dst = A.data() + r;  // column-major: the row is strided
      const Eigen::Index ld = A.outerStride();
      for (Eigen::Index c = 0; c < A.cols(); ++c) dst[c * ld] = 0.0;
      b[r] = 0.0;
    }
    h[r] = h_value;
    category[static_cast<std::size_t>(r)] = c;
    name_id[static_cast<std::size_t>(r)] = name;
    tightened[static_cast<std::size_t>(r)] = 0;
    return r;
  }
};

}  // namespace semsafe
