// rcfd_core: the RCFD runtime: one call per observation that diagnoses the channels, repairs
// the flagged ones, extracts the causal features and acts.
//
// The model is const and shared; each stream of observations owns a RuntimeState (the window of
// repaired past observations and the scratch space). After make_state(), step() performs no heap
// allocation (test_no_alloc proves it by counting malloc calls).
//
// step() runs in phases: receive (which channels are missing: NaN, infinite or stuck), normalise
// (the GCAN's graph of the observation and its window), diagnose (with a second opinion against
// the repaired past), track offsets (set_latch_offsets), write the output (the repaired
// observation), shift the window, act.
//
// The GCAN sees the observation s(t) as the state that followed the last action a(t-1), with the
// repaired s(t-1), s(t-2)... as its past (the reward is never a sender, so it is not needed). A
// channel that is NaN or infinite is always flagged and replaced by its prediction.
#pragma once

#include <algorithm>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "rcfd_core/data/policy_bundle.h"
#include "rcfd_core/rcfd/gcan.h"
#include "rcfd_core/rcfd/rcfd.h"

namespace rcfd {

struct RuntimeState {
  // normalised history, newest first: obs rows s(t-1), s(t-2), ... as received (NaN channels
  // repaired); act rows a(t-1), a(t-2), ...
  MatF past_obs, past_act;
  // the same observation rows as repaired (equal to past_obs where nothing was flagged), and how
  // many past rows still hold a repair
  MatF past_rep;
  int past_repaired = 0;
  int filled = 0;            // steps seen since reset
  int last_action_step = 0;  // the step whose action is past_act's newest row
  MatF feats, mask;
  GcanWorkspace ws;
  MatF feats_alt;  // the diagnosis against the repaired past (see RcfdRuntime::step)
  GcanWorkspace ws_alt;
  // the last observation as received and, per channel, how many messages in a row repeated it
  // bit for bit (stuck-channel check)
  VecF last_obs;
  std::vector<int> repeats;
  // per observation channel, this step: missing (NaN, infinite or stuck), hidden from the
  // diagnosis and predicted from the others
  std::vector<uint8_t> missing;
  // persistent offsets (normalised units; 0: none): an offset latched on a channel is subtracted
  // from its values until they fit without it again; it survives episode resets (a sensor's bias
  // is not the episode's). onset: the offset a strong, localised flag saw, onset_age the states
  // since (0: in the last state), while the candidate waits for a state that fits
  VecF bias, onset;
  std::vector<int> onset_age;
  VecF norm;
};

struct RuntimeOutput {
  VecF action;                 // act_dim, in [-1, 1]
  VecF scores;                 // obs_dim anomaly scores (robust units; compare with thresholds)
  VecF thresholds;             // obs_dim
  std::vector<uint8_t> flags;  // obs_dim, 1 = corrupted and repaired
  int flagged = 0;
  VecF repaired;  // obs_dim, raw units
  VecF causal;    // latent (or obs_dim without disentanglement): phi(s)
};

/// An RCFD model bundle: encoder, SCM, decoder and policy, the GCAN with its calibration when
/// given, channel names and normalisation from meta (its kind becomes "rcfd").
Bundle make_rcfd_bundle(PolicyMeta meta, RcfdAlgorithm& algo, const Gcan* gcan,
                        std::map<std::string, std::string> extra = {});

/// Writes make_rcfd_bundle(...) to path (atomic).
void save_rcfd_bundle(const std::string& path, PolicyMeta meta, RcfdAlgorithm& algo, const Gcan* gcan,
                      std::map<std::string, std::string> extra = {});

class RcfdRuntime {
 public:
  /// Loads an RCFD bundle; refuses one whose observation channels differ from expected (if given).
  explicit RcfdRuntime(const std::string& path, const std::vector<std::string>& expected_obs_names = {});
  RcfdRuntime(const Bundle& b, const std::string& path, const std::vector<std::string>& expected_obs_names = {});
  RuntimeState make_state() const;
  RuntimeOutput make_output() const;
  /// a new episode: forgets the window
  void reset(RuntimeState& st) const {
    st.filled = 0;
    st.last_action_step = 0;
    st.past_obs.setZero();
    st.past_rep.setZero();
    st.past_repaired = 0;
    st.past_act.setZero();
    st.last_obs.setConstant(std::numeric_limits<float>::quiet_NaN());
    std::fill(st.repeats.begin(), st.repeats.end(), 0);
    st.onset.setZero();
    std::fill(st.onset_age.begin(), st.onset_age.end(), 0);
  }
  /// replaces the action remembered for the next step's diagnosis (by default the one step()
  /// returned) with the command actually sent, e.g. a safe command
  void set_last_action(RuntimeState& st, const Eigen::Ref<const VecF>& action) const;
  /// diagnose, repair, disentangle, act (allocation-free)
  void step(RuntimeState& st, const Eigen::Ref<const VecF>& obs, RuntimeOutput& out) const;
  const PolicyMeta& meta() const { return meta_; }
  /// false: diagnose and report, but act on the observation as received (missing channels are
  /// still filled in); for measuring what repair is worth
  void set_repair(bool on) { repair_ = on; }
  bool repair() const { return repair_; }
  /// a channel whose value repeats bit for bit over n messages in a row while another channel
  /// changes is taken as stuck and treated like a missing one (predicted from the others); 0 or 1
  /// turns the check off (a sensor that quantises, e.g. an encoder at low speed, may repeat values);
  /// a velocity repeating at the observation's clipping bound (hopper, walker2d:
  /// MujocoEnv::kVelocityClip) is saturated
  void set_stuck_after(int n) { stuck_after_ = n; }
  int stuck_after() const { return stuck_after_; }
  /// Persistent offsets (off by default). A bias fits a window that holds the same bias; only its
  /// onset is inconsistent. On: a strong flag (score over kOnsetFactor x threshold) on one or two channels
  /// is a candidate onset; when a later state fits the received past (no flag at all) while the
  /// states between kept the channel flagged off the prediction on the onset's side (at most
  /// window - 2 of them: the past rows must fill with the offset first), it is taken as the onset of an offset, which
  /// is then subtracted (and the channel reported as repaired) until the values fit without it again; it survives
  /// episode resets. The risk: a strong false alarm followed by a fitting state latches an offset that nothing later
  /// contradicts (with the linear test system's small GCAN 42 % of clean states ended up flagged), so it is for
  /// deployments that expect biased sensors.
  void set_latch_offsets(bool on) { latch_offsets_ = on; }
  /// the factor on the thresholds while the window holds a repair (kAfterRepairThresholdFactor;
  /// 1 judges those states like any other)
  void set_after_repair_factor(float f) { after_repair_factor_ = std::max(f, kMinThresholdFactor); }
  float after_repair_factor() const { return after_repair_factor_; }
  bool latch_offsets() const { return latch_offsets_; }
  bool has_gcan() const { return has_gcan_; }
  bool disentangled() const { return disentangle_; }
  const Gcan& gcan() const { return gcan_; }
  const CausalVae& vae() const { return vae_; }
  const DeterministicTanhPolicy& actor() const { return actor_; }
  int latent() const { return latent_; }
  /// the policy alone, on causal features (or normalised observations without disentanglement)
  void act_on_features(const Eigen::Ref<const VecF>& f, Eigen::Ref<VecF> action) const { actor_.act(f, action); }

 private:
  void load(const Bundle& b, const std::string& path, const std::vector<std::string>& expected);
  // the phases of step() (with a GCAN), in order:
  // channel j as received, normalised, less its latched offset, clipped
  float corrected(const RuntimeState& st, const Eigen::Ref<const VecF>& obs, int j) const;
  // the stuck-channel check; st.missing
  void receive(RuntimeState& st, const Eigen::Ref<const VecF>& obs) const;
  // the graph of obs and the window into st.feats (and st.feats_alt with the repaired past)
  void normalise(RuntimeState& st, const Eigen::Ref<const VecF>& obs) const;
  // diagnoses and repairs the observation; returns how many channels were repaired, and in alt
  // whether the result lies in (st.feats_alt, st.ws_alt) rather than (st.feats, st.ws)
  int diagnose(RuntimeState& st, const Eigen::Ref<const VecF>& obs, bool& alt) const;
  // latches and ends persistent offsets (set_latch_offsets) from the diagnosis in ws
  void track_offsets(RuntimeState& st, const Eigen::Ref<const VecF>& obs, const GcanWorkspace& ws, int count) const;
  // scores, flags and the repaired observation (raw units) into out
  void write_output(const RuntimeState& st, const Eigen::Ref<const VecF>& obs, const MatF& feats,
                    const GcanWorkspace& ws, RuntimeOutput& out) const;
  // the observation becomes the newest row of the window
  void shift_window(RuntimeState& st, const Eigen::Ref<const VecF>& obs, const MatF& feats, const GcanWorkspace& ws,
                    int count) const;
  // (with or without a GCAN) causal features and the action from out.repaired; remembers the action
  void act(RuntimeState& st, RuntimeOutput& out) const;
  PolicyMeta meta_;
  bool has_gcan_ = false, disentangle_ = true, repair_ = true;
  int stuck_after_ = 3;
  bool latch_offsets_ = false;
  float after_repair_factor_ = kAfterRepairThresholdFactor;
  VecF saturation_;  // per observation channel: |value| at which repeats are saturation, not stuck
  int latent_ = 0;
  Gcan gcan_;
  CausalVae vae_;
  DeterministicTanhPolicy actor_;
  MatF mask_full_;
};

}  // namespace rcfd
