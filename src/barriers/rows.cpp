#include <limits>

#include "semsafe/barriers/rows.hpp"

namespace semsafe {

const char* category_name(BarrierCategory c) noexcept {
  switch (c) {
    case BarrierCategory::kLimit: return "C_lim";
    case BarrierCategory::kSelf: return "C_self";
    case BarrierCategory::kEnvironment: return "C_env";
    case BarrierCategory::kSemantic: return "C_sem";
  }
  return "C_?";
}

RowSet::RowSet(int capacity, int n)
    : A(Eigen::MatrixXd::Zero(capacity, n)),
      b(Eigen::VectorXd::Zero(capacity)),
      h(Eigen::VectorXd::Zero(capacity)),
      category(static_cast<std::size_t>(capacity), BarrierCategory::kLimit),
      name_id(static_cast<std::size_t>(capacity), 0),
      tightened(static_cast<std::size_t>(capacity), 0) {}


}  // namespace semsafe
