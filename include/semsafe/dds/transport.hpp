#pragma once
// semsafe::dds — a thin RAII layer over the Cyclone DDS C API: one participant in an explicitly
// configured domain, the four semsafe topics with their QoS (docs/evaluation.md, transport),
// readers, writers and a loaned take.
//
// Topics and QoS
//   semsafe_scene        SemanticScene   reliable, keep-last 1, transient-local; deadline D and
//                                        automatic liveliness with lease L on both ends, so that
//                                        the control node sees a dead semantic node (no sample
//                                        within D / lease expired) and goes conservative.
//   semsafe_command      NominalCommand  reliable, keep-last 1 per arm (key), transient-local.
//   semsafe_joint_state  JointState      best effort, keep-last 1 per arm (key), volatile.
//   semsafe_status       FilterStatus    reliable, keep-last 1, volatile.
//
// Configuration: `config` is a Cyclone configuration (a file path, a file:// URI or an XML
// fragment); empty = CYCLONEDDS_URI or Cyclone's defaults. The shipped loopback configuration is
// src/dds/config/loopback.xml (installed to share/semsafe/dds/). The domain id selects the ports,
// so parallel runs on separate ids do not see each other.
//
// Thread-safety: Cyclone entities may be used from any thread; one Participant per process is
// the intended use. Nothing here is for the 500 Hz loop: the control node's DDS thread owns the
// readers and writers and hands data to the loop through lock-free buffers.
#include <dds/dds.h>

#include <cstdint>
#include <string>

namespace semsafe::dds {

enum class Topic { kScene, kCommand, kJointState, kStatus };
const char* topic_name(Topic t) noexcept;

struct QosSettings {
  double scene_deadline_s = 1.0;  // the scene stream's offered and requested deadline (≥ 2 publisher periods)
  double scene_lease_s = 1.0;     // liveliness lease of the scene writer
};

class Participant {
 public:
  // Creates domain `domain_id` (0–230) with `config` and a participant in it. Throws
  // semsafe::Error (kInvalidArgument / kIo) with Cyclone's error text on failure.
  Participant(int domain_id, const std::string& config, QosSettings qos = {});
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  dds_entity_t handle() const noexcept { return participant_; }
  int domain_id() const noexcept { return domain_id_; }
  dds_entity_t topic(Topic t) const noexcept { return topics_[static_cast<int>(t)]; }
  // Writer / reader with the topic's QoS. Throws semsafe::Error on failure.
  dds_entity_t create_writer(Topic t);
  dds_entity_t create_reader(Topic t);
  const QosSettings& qos() const noexcept { return qos_; }

 private:
  dds_qos_t* make_qos(Topic t) const;
  int domain_id_;
  QosSettings qos_;
  dds_entity_t domain_ = 0;
  dds_entity_t participant_ = 0;
  dds_entity_t topics_[4] = {0, 0, 0, 0};
};

// Resolves a configuration argument: an existing file path becomes a file:// URI; anything else is
// passed to Cyclone as given.
std::string config_uri(const std::string& config);

// The shipped loopback configuration's path (source tree in a build, else the install prefix).
std::string default_loopback_config();

// Takes every available sample from `reader` (loaned) and calls f(const T&, const dds_sample_info_t&)
// for each one with valid data; returns the number of valid samples or a negative Cyclone code.
template <class T, class F>
int take_each(dds_entity_t reader, F&& f) {
  constexpr int kBatch = 16;
  void* samples[kBatch] = {};
  dds_sample_info_t infos[kBatch];
  int valid = 0;
  for (;;) {
    for (auto& s : samples) s = nullptr;
    const dds_return_t n = dds_take(reader, samples, infos, kBatch, kBatch);
    if (n < 0) return n;
    if (n == 0) return valid;
    for (int i = 0; i < n; ++i)
      if (infos[i].valid_data) {
        ++valid;
        f(*static_cast<const T*>(samples[i]), infos[i]);
      }
    dds_return_loan(reader, samples, n);
    if (n < kBatch) return valid;
  }
}

// Seconds to Cyclone's nanosecond durations.
inline dds_duration_t to_duration(double s) noexcept { return static_cast<dds_duration_t>(s * 1e9); }

}  // namespace semsafe::dds
