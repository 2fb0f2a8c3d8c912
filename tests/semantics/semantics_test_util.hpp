#pragma once
// Shared helpers for the semantics tests: the paper's cell, its rule context, the shipped scenes.
#include <gtest/gtest.h>

#include <string>

#include "semsafe/error.hpp"
#include "semsafe/model.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "paths.hpp"

namespace semsafe::testing {

inline const Cell& dual_cell() {
  static const Cell cell = Cell::from_json_file(model_path("cells/dual_ur.json"));
  return cell;
}
inline semantics::SceneLimits cell_limits(int max_objects = 32) { return semantics::SceneLimits::for_cell(dual_cell(), max_objects); }
inline semantics::RuleContext cell_context() { return semantics::RuleContext::for_cell(dual_cell()); }
inline semantics::Scene shipped_scene(const std::string& name) {
  return semantics::load_scene_file(model_path("scenes/" + name), cell_limits());
}

// Runs `f`, expects a semsafe::Error whose message contains every one of `needles`; returns it.
template <class F>
std::string expect_error(F&& f, std::initializer_list<const char*> needles, ErrorCode code = ErrorCode::kParse) {
  try {
    f();
  } catch (const Error& e) {
    const std::string msg = e.what();
    for (const char* n : needles) EXPECT_NE(msg.find(n), std::string::npos) << "missing \"" << n << "\" in: " << msg;
    EXPECT_EQ(static_cast<int>(e.code()), static_cast<int>(code)) << msg;
    return msg;
  }
  ADD_FAILURE() << "expected a semsafe::Error";
  return {};
}

}  // namespace semsafe::testing
