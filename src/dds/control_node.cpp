// semsafe-control-node: the real-time control node (docs/evaluation.md, transport). Reads every
// arm (RTDE or the in-process simulator), takes scenes and nominal commands from DDS, runs the
// safety filter at 500 Hz, writes the commands, publishes joint states and the filter status.
//
//   semsafe-control-node [--cell models/cells/dual_ur.json] [--level velocity|torque]
//       [--plant sim | --arm NAME=HOST:PORT ...] [--rate 500] [--scene-max-age 0.5]
//       [--domain 0] [--dds-config FILE|XML] [--name control] [--seconds 0]
//       [--no-realtime] [--cpu N] [--no-table]
//
// At exit (SIGINT / SIGTERM / --seconds) it prints one line "SUMMARY {json}" on stdout with the
// measured loop rate, deadline misses, counters and C_sem figures (ControlSummary::to_json).
#include <cstdio>
#include <thread>

#include "node_util.hpp"
#include "semsafe/dds/control.hpp"
#include "semsafe/dds/plant.hpp"
#include "semsafe/error.hpp"
#include "semsafe/model.hpp"
#ifdef SEMSAFE_DDS_HAVE_RTDE
#include "semsafe/dds/rtde_plant.hpp"
#endif

using namespace semsafe;
using namespace semsafe::dds;

namespace {

void usage() {
  std::fprintf(stderr,
               "usage: semsafe-control-node [--cell FILE] [--level velocity|torque] [--plant sim | --arm NAME=HOST:PORT ...]\n"
               "                            [--rate HZ] [--scene-max-age S] [--domain ID] [--dds-config FILE|XML]\n"
               "                            [--name NAME] [--seconds S] [--no-realtime] [--cpu N] [--no-table]\n");
}

Eigen::VectorXd home_posture(int dof) {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(dof);
  const double h[6] = {0.0, -1.6, 1.6, -1.6, -1.6, 0.0};
  for (int j = 0; j < dof && j < 6; ++j) q[j] = h[j];
  return q;
}

}  // namespace

int main(int argc, char** argv) {
  node::Args args(argc, argv);
  std::string cell_path = SEMSAFE_DDS_MODELS_DIR "/cells/dual_ur.json", plant = "sim";
  std::vector<std::string> arm_specs;
  ControlOptions opt;
  while (args.more()) {
    const std::string f = args.next_flag();
    if (f == "--cell") cell_path = args.value(f);
    else if (f == "--level") {
      const std::string l = args.value(f);
      if (l == "velocity") opt.level = FilterLevel::kVelocity;
      else if (l == "torque") opt.level = FilterLevel::kTorque;
      else {
        std::fprintf(stderr, "error: --level velocity|torque\n");
        return 2;
      }
    } else if (f == "--plant") plant = args.value(f);
    else if (f == "--arm") {
      arm_specs.push_back(args.value(f));
      plant = "rtde";
    } else if (f == "--rate") opt.rate_hz = args.number(f);
    else if (f == "--scene-max-age") opt.scene_max_age_s = args.number(f);
    else if (f == "--domain") opt.domain_id = args.integer(f);
    else if (f == "--dds-config") opt.dds_config = args.value(f);
    else if (f == "--name") opt.node_name = args.value(f);
    else if (f == "--seconds") opt.run_seconds = args.number(f);
    else if (f == "--no-realtime") opt.realtime = false;
    else if (f == "--cpu") opt.cpu = args.integer(f);
    else if (f == "--no-table") opt.environment.table = false;
    else if (f == "--help" || f == "-h") {
      usage();
      return 0;
    } else {
      std::fprintf(stderr, "error: unknown option %s\n", f.c_str());
      usage();
      return 2;
    }
  }
  node::install_stop_handlers();
  try {
    const Cell cell = Cell::from_json_file(cell_path);
    const double period = 1.0 / opt.rate_hz;
    std::vector<std::unique_ptr<ArmPlant>> plants;
    if (plant == "sim") {
      for (const CellRobot& r : cell.robots)
        plants.push_back(std::make_unique<SimArmPlant>(r.model, opt.level, period, home_posture(r.model.dof())));
    } else if (plant == "rtde") {
#ifdef SEMSAFE_DDS_HAVE_RTDE
      plants = make_rtde_plants(cell, arm_specs, opt.level, period);
#else
      throw Error(ErrorCode::kInvalidArgument, "this build has no RTDE support (src/rtde not built)");
#endif
    } else {
      throw Error(ErrorCode::kInvalidArgument, "--plant must be sim (or give --arm NAME=HOST:PORT)");
    }
    std::fprintf(stderr, "[%s] domain %d, %s level at %.0f Hz, %zu arms (%s)\n", opt.node_name.c_str(), opt.domain_id,
                 opt.level == FilterLevel::kTorque ? "torque" : "velocity", opt.rate_hz, plants.size(), plants.front()->describe().c_str());
    ControlNode control(cell, std::move(plants), opt);
    const ControlSummary s = control.run(node::g_stop);
    std::fprintf(stderr, "[%s] %s\n", opt.node_name.c_str(), s.realtime_note.c_str());
    std::printf("SUMMARY %s\n", s.to_json().c_str());
    std::fflush(stdout);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "semsafe-control-node: %s\n", e.what());
    return 1;
  }
}
