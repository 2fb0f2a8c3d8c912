// C ABI: robot models (JSON, URDF) and cells.
#include "semsafe.h"

#include <cmath>
#include <cstddef>
#include <cstdio>
#include <string>
#include <utility>

#include "internal.hpp"
#include "semsafe/model.hpp"

using namespace semsafe::capi;

namespace {

semsafe::UrdfOptions convert(const semsafe_urdf_options_t* in) {
  semsafe::UrdfOptions o;
  if (in == nullptr) return o;
  if (in->struct_size < kUrdfOptionsV1)
    fail(SEMSAFE_ERR_INVALID_ARGUMENT, "urdf options.struct_size " + num(in->struct_size) +
                                           " is smaller than the oldest layout (" + num(kUrdfOptionsV1) + ")");
  check_struct_tail(*in, "urdf options");
  if (!std::isfinite(in->acceleration_limit) || !std::isfinite(in->armature))
    fail(SEMSAFE_ERR_NOT_FINITE, "urdf options: acceleration_limit/armature is not finite");
  if (in->acceleration_limit <= 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "urdf options: acceleration_limit must be > 0");
  if (in->armature < 0.0) fail(SEMSAFE_ERR_INVALID_ARGUMENT, "urdf options: armature must be >= 0");
  o.acceleration_limit = in->acceleration_limit;
  o.armature = in->armature;
  if (in->base_link != nullptr) o.base_link = in->base_link;
  return o;
}

template <class F>
semsafe_status_t load_model(semsafe_model_t** out, char* err, std::size_t err_len, F&& make) noexcept {
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    *out = C(new ModelHandle{make()});
  });
}


}  // namespace

extern "C" {

// --- models --------------------------------------------------------------------------------------

void semsafe_urdf_options_default(semsafe_urdf_options_t* o) {
  if (o == nullptr) return;
  const semsafe::UrdfOptions d;
  *o = semsafe_urdf_options_t{};
  o->struct_size = sizeof(semsafe_urdf_options_t);
  o->acceleration_limit = d.acceleration_limit;
  o->armature = d.armature;
  o->base_link = nullptr;
}

semsafe_status_t semsafe_model_load_json_file(const char* path, semsafe_model_t** out, char* err, size_t err_len) {
  return load_model(out, err, err_len, [&] {
    if (path == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "path is NULL");
    return semsafe::Model::from_json_file(path);
  });
}

semsafe_status_t semsafe_model_load_urdf_file(const char* path, const semsafe_urdf_options_t* options,
                                              semsafe_model_t** out, char* err, size_t err_len) {
  return load_model(out, err, err_len, [&] {
    if (path == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "path is NULL");
    const semsafe::UrdfOptions o = convert(options);
    // URDF parsing of a missing file would otherwise read as a parse error: say it is I/O.
    if (std::FILE* fp = std::fopen(path, "rb")) std::fclose(fp);
    else fail(SEMSAFE_ERR_IO, std::string("cannot open '") + path + "'");
    return semsafe::Model::from_urdf_file(path, o);
  });
}

semsafe_status_t semsafe_model_load_urdf_string(const char* xml, const semsafe_urdf_options_t* options,
                                                semsafe_model_t** out, char* err, size_t err_len) {
  return load_model(out, err, err_len, [&] {
    if (xml == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "xml is NULL");
    const semsafe::UrdfOptions o = convert(options);
    return semsafe::Model::from_urdf_string(xml, o);
  });
}

void semsafe_model_destroy(semsafe_model_t* model) { delete H(model); }

semsafe_status_t semsafe_model_dof(const semsafe_model_t* model_, size_t* dof) {
  auto* model = H(model_);
  if (model == nullptr || dof == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *dof = static_cast<size_t>(model->model.dof());
  return SEMSAFE_OK;
}

const char* semsafe_model_name(const semsafe_model_t* model) { return model == nullptr ? "" : H(model)->model.name().c_str(); }

// --- cells ---------------------------------------------------------------------------------------

semsafe_status_t semsafe_cell_load_file(const char* path, semsafe_cell_t** out, char* err, size_t err_len) {
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (path == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "path is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    *out = C(new CellHandle{semsafe::Cell::from_json_file(path)});
  });
}

semsafe_status_t semsafe_cell_from_model(const semsafe_model_t* model_, double table_height, semsafe_cell_t** out,
                                         char* err, size_t err_len) {
  auto* model = H(model_);
  if (out != nullptr) *out = nullptr;
  return guarded(err, err_len, nullptr, 0, [&] {
    if (model == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "model is NULL");
    if (out == nullptr) fail(SEMSAFE_ERR_NULL_ARGUMENT, "out is NULL");
    if (!std::isfinite(table_height)) fail(SEMSAFE_ERR_NOT_FINITE, "table_height is not finite");
    semsafe::Cell c;
    c.name = model->model.name();
    c.table_height = table_height;
    c.robots.push_back(semsafe::CellRobot{model->model.name(), "single", model->model, ""});
    *out = C(new CellHandle{std::move(c)});
  });
}

void semsafe_cell_destroy(semsafe_cell_t* cell) { delete H(cell); }

semsafe_status_t semsafe_cell_dof(const semsafe_cell_t* cell_, size_t* dof) {
  auto* cell = H(cell_);
  if (cell == nullptr || dof == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *dof = static_cast<size_t>(cell->cell.total_dof());
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_cell_arm_count(const semsafe_cell_t* cell_, size_t* arms) {
  auto* cell = H(cell_);
  if (cell == nullptr || arms == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  *arms = cell->cell.robots.size();
  return SEMSAFE_OK;
}

semsafe_status_t semsafe_cell_arm_info(const semsafe_cell_t* cell_, size_t arm, size_t* dof, size_t* offset) {
  auto* cell = H(cell_);
  if (cell == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (arm >= cell->cell.robots.size()) return SEMSAFE_ERR_INVALID_ARGUMENT;
  size_t o = 0;
  for (size_t a = 0; a < arm; ++a) o += static_cast<size_t>(cell->cell.robots[a].model.dof());
  if (dof != nullptr) *dof = static_cast<size_t>(cell->cell.robots[arm].model.dof());
  if (offset != nullptr) *offset = o;
  return SEMSAFE_OK;
}

const char* semsafe_cell_arm_name(const semsafe_cell_t* cell_, size_t arm) {
  auto* cell = H(cell_);
  if (cell == nullptr || arm >= cell->cell.robots.size()) return nullptr;
  return cell->cell.robots[arm].name.c_str();
}

semsafe_status_t semsafe_cell_joint_limits(const semsafe_cell_t* cell_, double* position_min, double* position_max,
                                           double* velocity_max, double* torque_max, size_t n) {
  auto* cell = H(cell_);
  if (cell == nullptr) return SEMSAFE_ERR_NULL_ARGUMENT;
  if (n != static_cast<size_t>(cell->cell.total_dof())) return SEMSAFE_ERR_SIZE_MISMATCH;
  size_t i = 0;
  for (const semsafe::CellRobot& r : cell->cell.robots)
    for (int j = 0; j < r.model.dof(); ++j, ++i) {
      const semsafe::JointLimits& l = r.model.link(j).limits;
      if (position_min != nullptr) position_min[i] = l.position_min;
      if (position_max != nullptr) position_max[i] = l.position_max;
      if (velocity_max != nullptr) velocity_max[i] = l.velocity_max;
      if (torque_max != nullptr) torque_max[i] = l.torque_max;
    }
  return SEMSAFE_OK;
}

}  // extern "C"
