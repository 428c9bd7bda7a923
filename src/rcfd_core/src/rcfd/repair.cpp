// rcfd_core: the offline repair of a transition log (see repair.h).
#include "rcfd_core/rcfd/repair.h"

#include <algorithm>
#include <stdexcept>
#include <string>
#include <utility>

#include "rcfd_core/rcfd/episode_index.h"
#include "rcfd_core/rcfd/transition_graph.h"

namespace rcfd {

namespace {

// One pass over a log in episode order: each transition's observation (without duplicates),
// then its next observation, action and reward are diagnosed and repaired into `out`, the flags
// recorded in `flagged`.
class DatasetRepair {
 public:
  DatasetRepair(const Gcan& g, const Dataset& d, bool duplicates, bool action_check, Dataset& out, RepairFlags& flagged)
      : g_(g),
        d_(d),
        out_(out),
        flagged_(flagged),
        duplicates_(duplicates),
        check_acts_(action_check && !g.action_check.empty() && g.action_check.used),
        n_(g.nodes()),
        od_(g.obs_dim()),
        ad_(g.act_dim()),
        w_(g.config().window),
        idx_(d),
        feats_(w_ + 1, n_),
        full_(g.edge_mask()),
        other_(w_ + 1, n_),
        alt_(w_ + 1, n_),
        next_exact_(static_cast<size_t>(d.size()), 0) {
    ws_.flags.assign(static_cast<size_t>(n_), 0);  // reconcile_copies may set flags before any diagnosis
  }

  void transition(Eigen::Index i);

 private:
  // The context of a step (its past and the previous action): with duplicates the repaired copy,
  // whose states were decided by their duplicates; without, the logged values, exactly as in
  // calibration (a context of repaired values lets one false alarm breed the next)
  const Dataset& context() const { return duplicates_ ? out_ : d_; }
  void judge_observation(Eigen::Index i, int64_t p);
  void decide(const MatF& now_obs, Eigen::Index i, Eigen::Index k, const MatF& act, const MatF& rew, unsigned groups);
  void judge_with_duplicate(Eigen::Index i, int64_t p, int64_t q);
  void reconcile_copies(Eigen::Index i, int64_t q);
  void check_action(Eigen::Index i);
  void apply_action_check(Eigen::Index i);
  void check_action_without_duplicates(Eigen::Index i);
  void record_transition(Eigen::Index i);
  // the observation channels flagged in ws_ into element el of transition i
  void take_obs_flags(int el, Eigen::Index i) {
    for (int j = 0; j < od_; ++j)
      if (ws_.flags[static_cast<size_t>(j)]) flagged_.set(el, i, j);
  }
  // the flagged observation channels of the now row of f, in raw units, into column i of dst
  void write_obs(MatF& dst, Eigen::Index i, const MatF& f) const {
    for (int j = 0; j < od_; ++j)
      if (ws_.flags[static_cast<size_t>(j)]) dst(j, i) = raw_of(g_, j, f(0, j));
  }

  const Gcan& g_;
  const Dataset& d_;
  Dataset& out_;
  RepairFlags& flagged_;
  const bool duplicates_;
  // the inverse-dynamics check (ActionCheck) judges the actions instead of the GCAN, only where
  // both states of the transition are trusted: with duplicates, known exactly (their two copies
  // agree, or the corrupted copy took the clean one's value); without, flagged in no channel. A
  // state the GCAN predicted is not exact enough for inverse dynamics, and makes its clean action
  // look inconsistent
  const bool check_acts_;
  const int n_, od_, ad_, w_;
  const EpisodeIndex idx_;
  MatF feats_, full_, other_, alt_;
  GcanWorkspace ws_, ws_alt_;
  std::vector<uint8_t> next_exact_;  // per transition: its next state is known exactly
  ActionCheck::Work ac_w_;
  std::vector<uint8_t> ac_repair_;
};

void DatasetRepair::transition(Eigen::Index i) {
  const int64_t p = idx_.prev(i), q = idx_.next(i);
  // 1. the observation, as the state that followed the (repaired) previous transition; with
  // duplicates it was already decided together with the previous next observation. An episode's
  // first observation has no past to be judged against (the GCAN never learned that regime and
  // flagged most first states): it is taken as logged, as the runtime takes an episode's first
  // state.
  if (p >= 0 && !duplicates_) judge_observation(i, p);
  // 2. the transition itself: next observation, action and reward, after the repaired obs
  fill_graph(g_, d_.next_obs, i, i, context().obs, d_.act, d_.rew, idx_, feats_);
  if (duplicates_ && q >= 0)
    judge_with_duplicate(i, p, q);
  else
    decide(d_.next_obs, i, i, d_.act, d_.rew, kGroupObs | kGroupAct | kGroupRew);
  if (check_acts_ && !duplicates_) check_action_without_duplicates(i);
  record_transition(i);
}

void DatasetRepair::judge_observation(Eigen::Index i, int64_t p) {
  const Dataset& ctx = context();
  fill_graph(g_, d_.obs, i, p, ctx.obs, ctx.act, ctx.rew, idx_, feats_);
  decide(d_.obs, i, p, ctx.act, ctx.rew, kGroupObs);
  take_obs_flags(kElementObs, i);
  write_obs(out_.obs, i, feats_);
}

// Diagnoses feats_ (the graph of transition k with now_obs column i as its state), or without
// duplicates the better of feats_ and the same rows with the repaired observations as the past
// (Gcan::diagnose_in_better_past); leaves the result in feats_ and ws_.
void DatasetRepair::decide(const MatF& now_obs, Eigen::Index i, Eigen::Index k, const MatF& act, const MatF& rew,
                           unsigned groups) {
  if (duplicates_) {
    g_.diagnose(feats_, full_, groups, ws_);
    return;
  }
  fill_graph(g_, now_obs, i, k, out_.obs, act, rew, idx_, alt_);
  // a past that holds a repair asks for more evidence (kAfterRepairThresholdFactor)
  bool past_repaired = false;
  for (int64_t c = k, r = 1; c >= 0 && r < w_ && !past_repaired; c = idx_.prev(c), ++r)
    past_repaired = out_.obs.col(static_cast<Eigen::Index>(c)) != d_.obs.col(static_cast<Eigen::Index>(c));
  bool used_alt = false;
  g_.diagnose_in_better_past(feats_, &alt_, full_, groups, ws_, ws_alt_, &used_alt,
                             past_repaired ? kAfterRepairThresholdFactor : 1.0f);
  if (used_alt) {
    feats_.swap(alt_);
    std::swap(ws_, ws_alt_);
  }
}

// transition i whose next observation has a duplicate, the observation of transition q
void DatasetRepair::judge_with_duplicate(Eigen::Index i, int64_t p, int64_t q) {
  next_exact_[static_cast<size_t>(i)] = 1;
  if (!same_state(d_.next_obs, i, d_.obs, q)) reconcile_copies(i, q);
  const bool checked =
      check_acts_ && p >= 0 && next_exact_[static_cast<size_t>(p)] && next_exact_[static_cast<size_t>(i)];
  if (checked) check_action(i);
  g_.diagnose(feats_, full_, (checked ? 0u : static_cast<unsigned>(kGroupAct)) | kGroupRew, ws_);
}

// The two copies of a state differ: the copy that fits worse is corrupted; it takes the other's
// value when that one fits, else both are repaired by the GCAN. Leaves the decided next
// observation in feats_.
void DatasetRepair::reconcile_copies(Eigen::Index i, int64_t q) {
  other_ = feats_;
  for (int j = 0; j < od_; ++j) other_(0, j) = feature_of(g_, j, d_.obs(j, q));
  const float ra = g_.group_ratio(feats_, full_, 0, ws_), rb = g_.group_ratio(other_, full_, 0, ws_);
  const bool next_bad = ra >= rb;
  MatF& bad = next_bad ? feats_ : other_;
  MatF& good = next_bad ? other_ : feats_;
  const bool good_fits = (next_bad ? rb : ra) <= 1.0f;
  next_exact_[static_cast<size_t>(i)] = good_fits;
  if (good_fits) {
    for (int j = 0; j < n_; ++j) ws_.flags[static_cast<size_t>(j)] = j < od_ && bad(0, j) != good(0, j);
    for (int j = 0; j < od_; ++j) bad(0, j) = good(0, j);
  } else {
    std::fill(ws_.forced.begin(), ws_.forced.end(), 0);
    g_.diagnose(bad, full_, kGroupObs, ws_);
  }
  // bad now holds the decided state; record what changed
  if (next_bad) {
    take_obs_flags(kElementNextObs, i);
    for (int j = 0; j < od_; ++j)
      if (ws_.flags[static_cast<size_t>(j)]) out_.next_obs(j, i) = good_fits ? d_.obs(j, q) : raw_of(g_, j, bad(0, j));
  } else {
    take_obs_flags(kElementObs, q);
    for (int j = 0; j < od_; ++j)
      if (ws_.flags[static_cast<size_t>(j)]) out_.obs(j, q) = good_fits ? d_.next_obs(j, i) : raw_of(g_, j, bad(0, j));
  }
  if (!good_fits) {  // both fit badly: repair the other copy too
    g_.diagnose(good, full_, kGroupObs, ws_);
    if (next_bad) {
      take_obs_flags(kElementObs, q);
      write_obs(out_.obs, q, good);
    } else {
      take_obs_flags(kElementNextObs, i);
      write_obs(out_.next_obs, i, good);
    }
  }
  for (int j = 0; j < od_; ++j) feats_(0, j) = feature_of(g_, j, out_.next_obs(j, i));
}

// judges transition i's action from its (decided) state and next state, repairs it in out_ and
// writes the result into the now row of feats_
void DatasetRepair::check_action(Eigen::Index i) {
  if (g_.action_check.check(out_.obs.col(i).data(), out_.next_obs.col(i).data(), d_.act.col(i).data(), i, ac_w_,
                            ac_repair_))
    apply_action_check(i);
}

// the channels the check flagged (ac_repair_, of its prediction ac_w_.a_hat) into out_ and feats_
void DatasetRepair::apply_action_check(Eigen::Index i) {
  const ActionCheck& ac = g_.action_check;
  for (int j = 0; j < ad_; ++j) {
    if (!ac_repair_[static_cast<size_t>(j)]) continue;
    flagged_.set(kElementAct, i, od_ + j);
    out_.act(j, i) = std::clamp(ac_w_.a_hat(j), ac.a_lo(j), ac.a_hi(j));
    feats_(0, od_ + j) = feature_of(g_, od_ + j, out_.act(j, i));
  }
}

// without duplicates, after the GCAN's diagnosis of transition i (in ws_ and feats_): where the
// GCAN flagged no channel of the state (judge_observation), the check judges the action in place
// of the GCAN's verdict on it. A corrupted action also makes the next state look wrong, and the
// GCAN may have blamed the next state: then the check's verdict is taken only when it flags the
// action and the logged next state fits again with the repaired action in its place (the next
// state is then kept as logged); else the GCAN's verdict stands.
void DatasetRepair::check_action_without_duplicates(Eigen::Index i) {
  for (int j = 0; j < od_; ++j)
    if (flagged_.get(kElementObs, i, j)) return;
  bool next_flagged = false;
  for (int j = 0; j < od_; ++j) next_flagged = next_flagged || ws_.flags[static_cast<size_t>(j)];
  if (next_flagged) {
    const ActionCheck& ac = g_.action_check;
    if (!ac.check(d_.obs.col(i).data(), d_.next_obs.col(i).data(), d_.act.col(i).data(), i, ac_w_, ac_repair_)) return;
    fill_graph(g_, d_.next_obs, i, i, context().obs, d_.act, d_.rew, idx_, alt_);
    for (int j = 0; j < ad_; ++j)
      if (ac_repair_[static_cast<size_t>(j)])
        alt_(0, od_ + j) = feature_of(g_, od_ + j, std::clamp(ac_w_.a_hat(j), ac.a_lo(j), ac.a_hi(j)));
    std::fill(ws_alt_.forced.begin(), ws_alt_.forced.end(), 0);
    g_.diagnose(alt_, full_, kGroupObs, ws_alt_);
    for (int j = 0; j < od_; ++j)
      if (ws_alt_.flags[static_cast<size_t>(j)]) return;
    for (int j = 0; j < od_; ++j) {
      ws_.flags[static_cast<size_t>(j)] = 0;
      feats_(0, j) = feature_of(g_, j, d_.next_obs(j, i));
    }
  }
  for (int j = 0; j < ad_; ++j) {
    ws_.flags[static_cast<size_t>(od_ + j)] = 0;
    feats_(0, od_ + j) = feature_of(g_, od_ + j, d_.act(j, i));
  }
  if (next_flagged)
    apply_action_check(i);  // judged above, on the same (logged) states
  else
    check_action(i);
}

// the channels of transition i (next observation, action, reward) that ws_ flags, with their
// repaired values from feats_
void DatasetRepair::record_transition(Eigen::Index i) {
  for (int j = 0; j < n_; ++j) {
    if (!ws_.flags[static_cast<size_t>(j)]) continue;
    const int el = j < od_ ? kElementNextObs : j < od_ + ad_ ? kElementAct : kElementRew;
    flagged_.set(el, i, j);
    const float v = raw_of(g_, j, feats_(0, j));
    if (j < od_)
      out_.next_obs(j, i) = v;
    else if (j < od_ + ad_)
      out_.act(j - od_, i) = v;
    else
      out_.rew(0, i) = v;
  }
}

}  // namespace

Dataset repair_dataset(const Gcan& g, const Dataset& d, RepairReport* report, const std::vector<CorruptionEntry>* truth,
                       bool duplicates, bool action_check) {
  if (d.obs_dim() != g.obs_dim() || d.act_dim() != g.act_dim())
    throw std::invalid_argument("repair: the dataset's sizes (" + std::to_string(d.obs_dim()) + " obs, " +
                                std::to_string(d.act_dim()) + " act) differ from the GCAN's (" +
                                std::to_string(g.obs_dim()) + ", " + std::to_string(g.act_dim()) + ")");
  Dataset out = d;
  RepairFlags flagged(d.size(), g.nodes());
  DatasetRepair pass(g, d, duplicates, action_check, out, flagged);
  for (Eigen::Index i = 0; i < d.size(); ++i) pass.transition(i);
  if (report) *report = repair_report(g, d, out, flagged, truth);
  return out;
}

}  // namespace rcfd
