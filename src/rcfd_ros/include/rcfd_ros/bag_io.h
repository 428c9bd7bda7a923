// rcfd_ros: transition logs in rosbags.
//
// An rcfd transition bag holds one rcfd_msgs/DatasetInfo on `rcfd/dataset_info` followed by
// rcfd_msgs/Transition messages on `rcfd/transitions`, in order, stamped with simulated time.
#pragma once

#include <rcfd_core/data/corrupt.h>
#include <rcfd_core/data/dataset.h>

#include <string>
#include <vector>

namespace rcfd_ros {

constexpr const char* kDatasetInfoTopic = "rcfd/dataset_info";
constexpr const char* kTransitionTopic = "rcfd/transitions";
constexpr const char* kCorruptionTopic = "rcfd/corruption";  // rcfd_msgs/CorruptionRecord ground truth

/// Writes a transition bag atomically (temporary file, then rename). compression: none, lz4, bz2.
/// Message stamps: 1 s + global step * dt.
/// `records`, if given, are written as rcfd_msgs/CorruptionRecord on kCorruptionTopic, each
/// stamped like the transition it describes.
void write_transition_bag(const std::string& path, const rcfd::Dataset& d, double dt,
                          const std::string& compression = "bz2",
                          const std::vector<rcfd::CorruptionEntry>* records = nullptr);

/// One problem found while reading a bag: "error" findings make the bag unusable.
struct BagFinding {
  std::string severity;  // "error" or "warning"
  std::string message;   // names the topic and message index
};

struct BagReport {
  std::vector<BagFinding> findings;
  size_t messages = 0;
  double duration_s = 0;
  double dt = 0;  // the control period the transitions' stamps imply (0 with fewer than two)
  bool ok() const {
    for (const auto& f : findings)
      if (f.severity == "error") return false;
    return true;
  }
};

/// Reads and validates a transition bag: missing topics, wrong sizes, NaN/Inf, non-monotonic time,
/// episode/step discontinuities, episodes without an end. Throws std::runtime_error naming the
/// file, topic and message index when the bag cannot be used; otherwise fills the report.
/// `records`, if given, receives the bag's CorruptionRecords (empty for a clean log).
rcfd::Dataset read_transition_bag(const std::string& path, BagReport* report = nullptr,
                                  std::vector<rcfd::CorruptionEntry>* records = nullptr);

/// Checks that a file is a well-formed ROS bag (format 2.0) before the rosbag library reads it
/// (both readers below call it): every record's lengths inside the file, header fields well formed,
/// every chunk decompressing (none, bz2, lz4) to its stated size into whole records, every index
/// entry, chunk position and index position landing on a record of the kind rosbag expects there,
/// every connection referenced having its record. rosbag trusts all of these and reads out of bounds
/// when a corrupted or hostile file lies. Reads the file once, whole. Throws std::runtime_error
/// naming the file, the record's byte offset and what is wrong.
void check_bag_structure(const std::string& path);

/// Where a raw robot log keeps its streams (remappable).
struct RawLogTopics {
  std::string joint_states = "joint_states";  // sensor_msgs/JointState, mapped by joint name
  std::string reward = "rcfd/reward";         // rcfd_msgs/StepReward, stamped like the state it led to
};

/// Reads a raw log of joint states and step rewards into transitions for environment `env`,
/// aligned by header stamps with TransitionAssembler (see transition_assembler.h: the action is the
/// effort of s'; record times are ignored). Steps that cannot be proved complete are skipped and
/// reported; a missing topic, a wrong message type or a joint the env needs throws, naming the
/// topic and message index.
rcfd::Dataset read_raw_log_bag(const std::string& path, const std::string& env, const RawLogTopics& topics = {},
                               BagReport* report = nullptr);

}  // namespace rcfd_ros
