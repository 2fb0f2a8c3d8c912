// Internal header of the C ABI implementation (not installed): the objects behind the opaque
// handles, the handle casts, the guarded-call and error helpers and the oldest accepted struct
// layouts, shared by the translation units of capi/ (one per handle family, see capi/README.md).
//
// Rules kept in every one of them: every entry point catches everything (no C++ exception crosses
// the ABI); set-up functions may allocate; the [rt] functions (step, simulator calls, getters) only
// touch storage sized at creation, and format their error messages with snprintf into fixed buffers.
//
// Everything here lives in semsafe::capi with hidden visibility: libsemsafe.so exports only the
// semsafe_* functions of semsafe.h (capi/semsafe.map, tests/capi/check_exports.cmake).
#pragma once

#include "semsafe.h"

#include <Eigen/Core>
#include <cmath>
#include <cstdarg>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <new>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "semsafe/error.hpp"
#include "semsafe/filter.hpp"
#include "semsafe/model.hpp"
#include "semsafe/rules.hpp"
#include "semsafe/scene.hpp"
#include "semsafe/scene_buffer.hpp"
#include "semsafe/sim.hpp"

// True when a caller's struct of `size` bytes contains member `m` (appended fields).
#define SEMSAFE_HAS_FIELD(type, size, m) ((size) >= offsetof(type, m) + sizeof(((type*)nullptr)->m))

namespace semsafe {
namespace capi __attribute__((visibility("hidden"))) {

inline constexpr std::size_t kErrorCapacity = 512;

// Oldest known layouts (struct_size values accepted). These are the sizes of the first released
// layouts and never change; a later version appends fields and reads them only when
// struct_size says they are present.
inline constexpr uint32_t kUrdfOptionsV1 = sizeof(semsafe_urdf_options_t);
inline constexpr uint32_t kFilterSettingsV1 = offsetof(semsafe_filter_settings_t, speed_blend_per_m);
inline constexpr uint32_t kEnvironmentV1 = sizeof(semsafe_environment_t);
inline constexpr uint32_t kNominalV1 = sizeof(semsafe_nominal_t);
inline constexpr uint32_t kDiagnosticsV1 = offsetof(semsafe_diagnostics_t, scene_attached);
inline constexpr uint32_t kSceneSettingsV1 = sizeof(semsafe_scene_settings_t);
inline constexpr uint32_t kSceneDescV1 = offsetof(semsafe_scene_desc_t, safety_limits);
inline constexpr uint32_t kSafetyLimitsV1 = sizeof(semsafe_safety_limits_t);
inline constexpr uint32_t kStalePolicyV1 = offsetof(semsafe_stale_policy_t, tcp_speed_max_mps);  // 0.1 as first released
inline constexpr uint32_t kSimSettingsV1 = sizeof(semsafe_sim_settings_t);
static_assert(kFilterSettingsV1 == 256, "the first released semsafe_filter_settings_t layout is 256 bytes");
static_assert(kDiagnosticsV1 == 112, "the first released semsafe_diagnostics_t layout is 112 bytes");

// --- messages and errors (common.cpp) ------------------------------------------------------------

// snprintf into a fixed buffer (NULL or 0 capacity: nothing); never allocates. [rt]
void vformat(char* buf, std::size_t cap, const char* fmt, va_list ap) noexcept;
void format(char* buf, std::size_t cap, const char* fmt, ...) noexcept __attribute__((format(printf, 3, 4)));
// A failing call's message into a handle's last-error buffer (as format); returns `st`. [rt]
semsafe_status_t report(char* buf, std::size_t cap, semsafe_status_t st, const char* fmt, ...) noexcept __attribute__((format(printf, 4, 5)));

// Carries a status and message out of a set-up helper (caught in the entry point).
struct CapiError {
  semsafe_status_t status;
  std::string message;
};

semsafe_status_t status_of(semsafe::ErrorCode c) noexcept;

[[noreturn]] void fail(semsafe_status_t st, std::string msg);

// Largest struct_size an input struct may declare (a newer header's layout; beyond it, not a size).
inline constexpr uint32_t kMaxStructSize = 4096;
// The offset of the first non-zero byte of an input struct beyond this library's layout (a caller
// compiled against a newer header), or 0 when that tail is all zero. [rt]
template <class T>
std::size_t unknown_tail_byte(const T& in) noexcept {
  const auto* p = reinterpret_cast<const unsigned char*>(&in);
  for (std::size_t k = sizeof(T); k < in.struct_size; ++k)
    if (p[k] != 0) return k;
  return 0;
}
// An input struct from a newer header is accepted only when every field this library does not
// know is zero: a set field of a newer semsafe (a future safety setting) is never ignored silently.
template <class T>
void check_struct_tail(const T& in, const char* what) {
  if (in.struct_size > kMaxStructSize)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, std::string(what) + ".struct_size " + std::to_string(in.struct_size) + " is not a layout size (at most " +
                                           std::to_string(kMaxStructSize) + ")");
  if (const std::size_t at = unknown_tail_byte(in); at != 0)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, std::string(what) + ".struct_size " + std::to_string(in.struct_size) + " is larger than this library's layout (" +
                                           std::to_string(sizeof(T)) + " bytes) and byte " + std::to_string(at) +
                                           " of the unknown tail is set: a field of a newer semsafe that this library would ignore");
}

// Runs a set-up body, translating every exception into (status, message). The message goes to
// `buf` (a handle's last-error buffer or a caller buffer); `buf2` receives a copy when non-NULL.
template <class F>
semsafe_status_t guarded(char* buf, std::size_t cap, char* buf2, std::size_t cap2, F&& body) noexcept {
  semsafe_status_t st = SEMSAFE_OK;
  auto put = [&](const char* msg) noexcept {
    format(buf, cap, "%s", msg);
    format(buf2, cap2, "%s", msg);
  };
  try {
    body();
    put("");
    return SEMSAFE_OK;
  } catch (const CapiError& e) {
    st = e.status;
    put(e.message.c_str());
  } catch (const semsafe::Error& e) {
    st = status_of(e.code());
    put(e.what());
  } catch (const std::bad_alloc&) {
    st = SEMSAFE_ERR_OUT_OF_MEMORY;
    put("out of memory");
  } catch (const std::exception& e) {
    st = SEMSAFE_ERR_INTERNAL;
    put(e.what());
  } catch (...) {
    st = SEMSAFE_ERR_INTERNAL;
    put("unknown C++ exception");
  }
  return st;
}

// Decimal text of an integer. (Not std::to_string: its libstdc++ implementation instantiates
// function-local statics with default visibility and STB_GNU_UNIQUE binding, which would be
// exported from libsemsafe.so despite -fvisibility=hidden; tests/capi/check_exports.cmake checks.)
template <class T>
std::string num(T v) {
  char buf[32];
  if constexpr (std::is_signed_v<T>) std::snprintf(buf, sizeof buf, "%lld", static_cast<long long>(v));
  else std::snprintf(buf, sizeof buf, "%llu", static_cast<unsigned long long>(v));
  return buf;
}

inline bool finite3(const double* v) { return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]); }

// R orthonormal with det +1 (1e-6): task target rotations (filter.cpp), scene poses (scene.cpp).
bool rotation_ok(const Eigen::Matrix3d& R);

// --- handle types ------------------------------------------------------------------------------

struct ModelHandle {
  semsafe::Model model;
};

struct CellHandle {
  semsafe::Cell cell;
};

struct SceneHandle;

struct FilterHandle {
  semsafe::CellFilter filter;
  SceneHandle* scene = nullptr;          // attached scene (one reader per scene)
  std::vector<semsafe::Data> gravity_ws;  // per arm, for semsafe_filter_gravity
  std::size_t max_obstacles = 0, max_moving = 0;
  semsafe::Nominal nom_posture;  // posture given (posture sized n)
  semsafe::Nominal nom_free;     // posture empty (= the first q seen)
  semsafe_status_t last_status = SEMSAFE_ERR_WRONG_STATE;  // no step yet
  uint64_t steps = 0, rejected = 0;
  // the step in progress: its q / qd when of the cell's length (else NULL), and whether the core
  // already braked (a rejection it found itself)
  const double* step_q = nullptr;
  const double* step_qd = nullptr;
  bool core_braked = false;
  Eigen::VectorXd scratch_cmd;  // the braking command nobody can receive (command_out unusable)
  mutable char last_error[kErrorCapacity] = {0};  // mutable: const getters report their failures too

  explicit FilterHandle(semsafe::CellFilter f) : filter(std::move(f)) {
    const semsafe::Cell& c = filter.cell();
    for (semsafe::Nominal* nm : {&nom_posture, &nom_free}) {
      nm->targets.assign(c.robots.size(), semsafe::TaskTarget{});
      nm->joint_command = Eigen::VectorXd::Zero(layout().dof());
    }
    nom_posture.posture = Eigen::VectorXd::Zero(layout().dof());
    scratch_cmd = Eigen::VectorXd::Zero(layout().dof());
    gravity_ws.reserve(c.robots.size());
    for (const auto& robot : c.robots) gravity_ws.emplace_back(robot.model);
  }
  ~FilterHandle();  // releases the attached scene (filter.cpp)
  FilterHandle(const FilterHandle&) = delete;
  FilterHandle& operator=(const FilterHandle&) = delete;

  const semsafe::JointLayout& layout() const noexcept { return filter.layout(); }
  std::size_t n() const noexcept { return static_cast<std::size_t>(filter.dof()); }

  // Rejects a step: the braking command out (the core's, from step_q / step_qd when usable; the
  // core counts the rejection and may latch the protective stop), message, counters. [rt]
  semsafe_status_t reject(semsafe_status_t st, double* cmd, std::size_t n_out, const char* fmt, ...) noexcept
      __attribute__((format(printf, 5, 6))) {
    if (!core_braked) {
      const bool usable = cmd != nullptr && n_out == n();
      Eigen::Map<Eigen::VectorXd> out(usable ? cmd : scratch_cmd.data(), static_cast<Eigen::Index>(n()));
      filter.reject_step(step_q, step_qd, out);
    }
    va_list ap;
    va_start(ap, fmt);
    char tmp[kErrorCapacity - 32];
    vformat(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    format(last_error, sizeof last_error, "semsafe_filter_step: %s", tmp);
    last_status = st;
    ++rejected;
    return st;
  }
};

struct SimHandle {
  semsafe::sim::CellSimulator sim;
  mutable char last_error[kErrorCapacity] = {0};  // mutable: const getters report their failures too

  explicit SimHandle(semsafe::sim::CellSimulator s) : sim(std::move(s)) {}
  const semsafe::JointLayout& layout() const noexcept { return sim.layout(); }
  std::size_t n() const noexcept { return static_cast<std::size_t>(sim.layout().dof()); }
  semsafe_status_t error(semsafe_status_t st, const char* fmt, ...) noexcept __attribute__((format(printf, 3, 4))) {
    va_list ap;
    va_start(ap, fmt);
    vformat(last_error, sizeof last_error, fmt, ap);
    va_end(ap);
    return st;
  }
  semsafe_status_t ok() noexcept {
    last_error[0] = '\0';
    return SEMSAFE_OK;
  }
};

// A scene buffer for one cell: the writer side's parse/merge context and the hand-over buffer.
struct SceneHandle {
  semsafe::semantics::SceneBuffer buffer;
  semsafe::semantics::SceneLimits limits;   // max_objects, the cell's arm names
  semsafe::semantics::RuleContext context;  // arm and link names for rule subjects
  bool builtin = true;
  FilterHandle* attached = nullptr;         // the one reader
  std::vector<std::string> rule_names;      // active merged rules of the last publication
  mutable char last_error[kErrorCapacity] = {0};  // mutable: const getters report their failures too

  SceneHandle(const semsafe::Cell& cell, const semsafe::semantics::SceneCapacity& cap, double max_age_s, bool use_builtin)
      : buffer(cap, max_age_s),
        limits(semsafe::semantics::SceneLimits::for_cell(cell, cap.max_objects)),
        context(semsafe::semantics::RuleContext::for_cell(cell)),
        builtin(use_builtin) {}
  ~SceneHandle() {
    if (attached != nullptr) {
      attached->filter.attach_scene(nullptr);
      attached->scene = nullptr;
    }
  }
};

// The opaque C handle types (semsafe_filter_t & co.) are only declared, never defined, in every
// translation unit of capi/, so that their debug information, which abidw reads for the ABI check,
// stays opaque; the objects behind them are the *Handle types above, reached through these casts.
#define SEMSAFE_HANDLE_CASTS(c_type, cpp_type)                                                    \
  [[maybe_unused]] inline cpp_type* H(c_type* p) noexcept { return reinterpret_cast<cpp_type*>(p); } \
  [[maybe_unused]] inline const cpp_type* H(const c_type* p) noexcept { return reinterpret_cast<const cpp_type*>(p); } \
  [[maybe_unused]] inline c_type* C(cpp_type* p) noexcept { return reinterpret_cast<c_type*>(p); }
SEMSAFE_HANDLE_CASTS(semsafe_model_t, ModelHandle)
SEMSAFE_HANDLE_CASTS(semsafe_cell_t, CellHandle)
SEMSAFE_HANDLE_CASTS(semsafe_filter_t, FilterHandle)
SEMSAFE_HANDLE_CASTS(semsafe_sim_t, SimHandle)
SEMSAFE_HANDLE_CASTS(semsafe_scene_t, SceneHandle)
#undef SEMSAFE_HANDLE_CASTS

}  // namespace capi
}  // namespace semsafe
