// Result storage and status names shared by the dense and sparse QP solvers.
#include "semsafe/error.hpp"
#include "semsafe/qp.hpp"

namespace semsafe::qp {

const char* status_name(Status s) noexcept {
  switch (s) {
    case Status::kSolved: return "solved";
    case Status::kInfeasible: return "infeasible";
    case Status::kIterationLimit: return "iteration_limit";
    case Status::kTimeLimit: return "time_limit";
    case Status::kNotConvex: return "not_convex";
    case Status::kInvalidInput: return "invalid_input";
  }
  return "unknown";
}

Result::Result(int n_max, int m_max) {
  if (n_max < 0 || m_max < 0) {
    throw Error(ErrorCode::kInvalidArgument, "qp::Result: negative capacity");
  }
  x_.setZero(n_max);
  z_.setZero(n_max);
  cert_z_.setZero(n_max);
  y_.setZero(m_max);
  slack_.setZero(m_max);
  cert_y_.setZero(m_max);
  row_active_.assign(static_cast<size_t>(m_max), ActiveSide::kInactive);
  bound_active_.assign(static_cast<size_t>(n_max), ActiveSide::kInactive);
}

}  // namespace semsafe::qp
