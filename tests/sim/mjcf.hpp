#pragma once
// MJCF generator for the MuJoCo cross-check (tests only; MuJoCo is not a dependency of the core).
//
// Builds the same multibody as a list of semsafe Models: one top-level body per arm at its base
// pose (no joint: welded to the world), then one body per link nested along Model::parent, placed at
// the joint placement X_j with a hinge joint through the body origin about the same axis, and an
// <inertial> with the link's mass, CoM and full inertia tensor (about the CoM, link axes), and the
// joint's armature (reflected rotor inertia, the same term semsafe adds to M's diagonal). There are
// no geoms (so no contacts), and (unless asked for) no damping, friction loss, springs or joint limits, so MuJoCo
// integrates exactly (M + diag(armature)) q̈ + c + g = qfrc_applied. Gravity is the first model's.
#include <string>
#include <vector>

#include "semsafe/model.hpp"

namespace semsafe::testing {

struct MjcfOptions {
  double timestep = 1e-4;         // [s]
  std::string integrator = "RK4";  // "RK4" or "Euler" (MuJoCo's semi-implicit Euler)
  double damping = 0.0;            // viscous joint damping, every joint [N·m·s/rad] (default none)
};

// The MJCF document; joint k of arm a is named "a<a>_<joint name>" and its body "a<a>_<link name>".
std::string mjcf_from_models(const std::vector<Model>& models, const MjcfOptions& options = {});

// Writes `text` to a fresh file under the system temp directory and returns its path.
std::string write_temp_file(const std::string& stem, const std::string& text);

}  // namespace semsafe::testing
