// rcfd_core: the RCFD runtime (see runtime.h).
#include "rcfd_core/rcfd/runtime.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>

#include "rcfd_core/env/env.h"

namespace rcfd {

Bundle make_rcfd_bundle(PolicyMeta meta, RcfdAlgorithm& algo, const Gcan* gcan,
                        std::map<std::string, std::string> extra) {
  const RcfdConfig& r = algo.config();
  meta.kind = "rcfd";
  meta.hidden = r.actor_hidden;
  extra["rcfd.rcfd"] = nlohmann::json{
      {"latent", r.latent},
      {"encoder_hidden", r.encoder_hidden},
      {"decoder_hidden", r.decoder_hidden},
      {"actor_hidden", r.actor_hidden},
      {"disentangle", r.disentangle},
      {"perturbation", r.perturbation},
      {"awr", r.awr},
      {"gcan",
       gcan != nullptr}}.dump();
  std::function<void(Bundle&)> add;
  if (gcan) add = [&](Bundle& b) { gcan->save(b); };
  return make_policy_bundle(meta, algo.actor_params(), extra, add);
}

void save_rcfd_bundle(const std::string& path, PolicyMeta meta, RcfdAlgorithm& algo, const Gcan* gcan,
                      std::map<std::string, std::string> extra) {
  make_rcfd_bundle(std::move(meta), algo, gcan, std::move(extra)).save(path);
}

RcfdRuntime::RcfdRuntime(const std::string& path, const std::vector<std::string>& expected) {
  load(Bundle::load(path), path, expected);
}

RcfdRuntime::RcfdRuntime(const Bundle& b, const std::string& path, const std::vector<std::string>& expected) {
  load(b, path, expected);
}

void RcfdRuntime::load(const Bundle& b, const std::string& path, const std::vector<std::string>& expected) {
  meta_ = read_policy_meta(b, path, expected);
  complete_robot_contract(meta_);
  if (meta_.kind != "rcfd")
    throw std::runtime_error("model bundle " + path + ": policy kind '" + meta_.kind + "', expected rcfd");
  nlohmann::json c;
  try {
    c = nlohmann::json::parse(b.meta("rcfd.rcfd"));
    latent_ = c.at("latent");
    disentangle_ = c.at("disentangle");
    has_gcan_ = c.at("gcan");
    const int od = static_cast<int>(meta_.obs_names.size()), ad = static_cast<int>(meta_.act_names.size());
    const auto enc = c.at("encoder_hidden").get<std::vector<int>>(),
               dec = c.at("decoder_hidden").get<std::vector<int>>(), act = c.at("actor_hidden").get<std::vector<int>>();
    auto layers = [](int64_t in, const std::vector<int>& hidden, int64_t out) {
      std::vector<int64_t> l{in};
      l.insert(l.end(), hidden.begin(), hidden.end());
      l.push_back(out);
      return l;
    };
    b.check_layer_sizes("rcfd.rcfd latent", {latent_, latent_});
    b.check_layer_sizes("rcfd.rcfd encoder_hidden", layers(od, enc, 4 * int64_t{latent_}));
    b.check_layer_sizes("rcfd.rcfd decoder_hidden", layers(2 * int64_t{latent_}, dec, od));
    b.check_layer_sizes("rcfd.rcfd actor_hidden", layers(disentangle_ ? latent_ : od, act, ad));
    vae_ = CausalVae(od, latent_, enc, dec);
    actor_ = DeterministicTanhPolicy("policy", disentangle_ ? latent_ : od, ad, act);
    ParamList p;
    vae_.collect(p);
    actor_.collect(p);
    b.get(p);
    // the SCM has no self-loops: a bundle whose adjacency has a diagonal was trained by an rcfd
    // whose SCM layer used it, and would be served differently from how it was trained
    if (disentangle_ && vae_.adjacency().value.diagonal().cwiseAbs().maxCoeff() != 0.0f)
      throw std::runtime_error(
          "vae.scm_adjacency has a non-zero diagonal (trained with self-loops in the SCM, by an earlier rcfd): "
          "retrain the model");
    vae_.refresh();
    if (has_gcan_) {
      gcan_ = Gcan::load(b);
      gcan_.freeze();
      if (gcan_.obs_dim() != od || gcan_.act_dim() != ad)
        throw std::runtime_error("the GCAN's sizes differ from the policy's channels");
      mask_full_ = gcan_.edge_mask();
      // a velocity the observation clips (the robot's velocity_clip; hopper, walker2d: |qvel| <= 10)
      // repeats at the bound legitimately: that is saturation, not a stuck sensor
      saturation_ = VecF::Constant(od, std::numeric_limits<float>::infinity());
      for (int j = 0; j < od; ++j) {
        const std::string& name = meta_.obs_names[static_cast<size_t>(j)];
        const std::string suffix = "/velocity";
        if (meta_.velocity_clip > 0 && name.size() > suffix.size() &&
            name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0)
          saturation_(j) = static_cast<float>(meta_.velocity_clip);
      }
    }
  } catch (const std::runtime_error& e) {
    throw std::runtime_error("model bundle " + path + ": " + e.what());
  } catch (const std::exception& e) {
    throw std::runtime_error("model bundle " + path + ": bad RCFD metadata: " + e.what());
  }
}

RuntimeState RcfdRuntime::make_state() const {
  RuntimeState st;
  const int od = static_cast<int>(meta_.obs_names.size());
  if (has_gcan_) {
    const int n = gcan_.nodes(), w = gcan_.config().window;
    const int ad = static_cast<int>(meta_.act_names.size());
    st.past_obs = MatF::Zero(w - 1, od);
    st.past_rep = MatF::Zero(w - 1, od);
    st.past_act = MatF::Zero(w, ad);
    st.feats = MatF::Zero(w + 1, n);
    st.mask = mask_full_;
    // size every workspace buffer once
    gcan_.predict(st.feats, mask_full_, st.ws);
    st.ws.mask = mask_full_;
    st.ws.forced.assign(static_cast<size_t>(n), 0);
    st.ws.flags.assign(static_cast<size_t>(n), 0);
    st.ws.scores = VecF::Zero(n);
    st.feats_alt = st.feats;
    gcan_.predict(st.feats_alt, mask_full_, st.ws_alt);
    st.ws_alt.mask = mask_full_;
    st.ws_alt.forced.assign(static_cast<size_t>(n), 0);
    st.ws_alt.flags.assign(static_cast<size_t>(n), 0);
    st.ws_alt.scores = VecF::Zero(n);
    for (GcanWorkspace* ws : {&st.ws, &st.ws_alt}) {  // diagnose()'s buffers
      ws->cur = VecF::Zero(n);
      ws->known = VecF::Zero(n);
    }
  }
  st.norm = VecF::Zero(od);
  st.last_obs = VecF::Constant(od, std::numeric_limits<float>::quiet_NaN());
  st.repeats.assign(static_cast<size_t>(od), 0);
  st.missing.assign(static_cast<size_t>(od), 0);
  st.bias = VecF::Zero(od);
  st.onset = VecF::Zero(od);
  st.onset_age.assign(static_cast<size_t>(od), 0);
  return st;
}

RuntimeOutput RcfdRuntime::make_output() const {
  const int od = static_cast<int>(meta_.obs_names.size()), ad = static_cast<int>(meta_.act_names.size());
  RuntimeOutput o;
  o.action = VecF::Zero(ad);
  o.scores = VecF::Zero(od);
  o.thresholds = VecF::Zero(od);
  for (int j = 0; j < od && has_gcan_; ++j) o.thresholds(j) = gcan_.stats[static_cast<size_t>(j)].threshold;
  o.flags.assign(static_cast<size_t>(od), 0);
  o.repaired = VecF::Zero(od);
  o.causal = VecF::Zero(disentangle_ ? latent_ : od);
  return o;
}

// the value as received, normalised, less a latched offset
float RcfdRuntime::corrected(const RuntimeState& st, const Eigen::Ref<const VecF>& obs, int j) const {
  return std::clamp((obs(j) - gcan_.scale_mean(j)) / gcan_.scale_std(j) - st.bias(j), -kFeatureClip, kFeatureClip);
}

// Missing channels: NaN/Inf, or stuck (the same value over stuck_after_ messages while another
// channel moves, away from the channel's saturation): hidden from the diagnosis and predicted from
// the others.
void RcfdRuntime::receive(RuntimeState& st, const Eigen::Ref<const VecF>& obs) const {
  const int od = gcan_.obs_dim();
  bool moving = false;
  for (int j = 0; j < od; ++j) {
    const bool same = std::isfinite(obs(j)) && obs(j) == st.last_obs(j);
    st.repeats[static_cast<size_t>(j)] = same ? st.repeats[static_cast<size_t>(j)] + 1 : 0;
    moving = moving || (std::isfinite(obs(j)) && !same);
    st.last_obs(j) = obs(j);
  }
  for (int j = 0; j < od; ++j)
    st.missing[static_cast<size_t>(j)] =
        !std::isfinite(obs(j)) ||
        (stuck_after_ > 1 && moving && st.repeats[static_cast<size_t>(j)] >= stuck_after_ - 1 &&
         std::abs(obs(j)) < saturation_(j));
}

void RcfdRuntime::normalise(RuntimeState& st, const Eigen::Ref<const VecF>& obs) const {
  const Gcan& g = gcan_;
  const int od = g.obs_dim(), ad = g.act_dim(), n = g.nodes(), w = g.config().window;
  auto missing = [&](int j) { return st.missing[static_cast<size_t>(j)] != 0; };
  for (int j = 0; j < od; ++j) st.feats(0, j) = missing(j) ? 0.0f : corrected(st, obs, j);
  for (int r = 0; r < w; ++r) {
    if (r > 0) st.feats.row(r).head(od) = st.past_obs.row(r - 1);
    st.feats.row(r).segment(od, ad) = st.past_act.row(r);
    st.feats(r, n - 1) = 0.0f;
  }
  // known current values: the observation's present channels and, after the first step, the
  // last action
  for (int j = 0; j < n; ++j)
    st.feats(w, j) = j < od ? (missing(j) ? 0.0f : 1.0f) : j < od + ad ? (st.filled > 0 ? 1.0f : 0.0f) : 0.0f;
  for (int j = 0; j < n; ++j) st.ws.forced[static_cast<size_t>(j)] = j < od && missing(j);
  // the same rows with the repaired past, for a second opinion (see diagnose)
  if (st.past_repaired > 0) {
    st.feats_alt = st.feats;  // same size: no allocation
    for (int r = 1; r < w; ++r) st.feats_alt.row(r).head(od) = st.past_rep.row(r - 1);
  }
}

int RcfdRuntime::diagnose(RuntimeState& st, const Eigen::Ref<const VecF>& obs, bool& alt) const {
  const int od = gcan_.obs_dim(), n = gcan_.nodes();
  // An episode's first state has no past to be judged against: the GCAN learned every channel
  // from the others' past and the last action, never from a blank window, and it flagged the
  // first state of nearly every episode (hopper, walker2d: 20 of 20). So only its missing
  // channels are decided (predicted from the others); the rest is taken as received.
  const bool first = st.filled == 0;
  bool any_missing = false;
  for (int j = 0; j < od; ++j) any_missing = any_missing || st.missing[static_cast<size_t>(j)];
  alt = false;
  int count = 0;
  if (!first || any_missing) {
    // a flagged state after a repaired one gets a second opinion against the repaired past
    // (Gcan::diagnose_in_better_past; a missing channel is repaired in the received past)
    count =
        gcan_.diagnose_in_better_past(st.feats, st.past_repaired > 0 ? &st.feats_alt : nullptr, mask_full_, kGroupObs,
                                      st.ws, st.ws_alt, &alt, st.past_repaired > 0 ? after_repair_factor_ : 1.0f);
  } else {
    std::fill(st.ws.flags.begin(), st.ws.flags.end(), 0);
    st.ws.scores.setZero();
  }
  if (first && any_missing) {  // keep the missing channels' repairs only (no alternative past yet: st.feats, st.ws)
    count = 0;
    for (int j = 0; j < n; ++j) {
      uint8_t& f = st.ws.flags[static_cast<size_t>(j)];
      if (f && !st.ws.forced[static_cast<size_t>(j)]) {
        if (j < od) st.feats(0, j) = corrected(st, obs, j);
        f = 0;
      }
      count += f;
    }
  }
  return count;
}

// Persistent offsets (set_latch_offsets). A fault that holds still (a bias) fits a window that
// holds it too: only its onset is inconsistent. A strong flag on one or two channels (score over
// kOnsetFactor x threshold) marks a candidate onset with the offset seen (value - prediction).
// The window's past rows fill with the offset one state at a time, so the states right after the
// onset may still be flagged: the candidate waits while its channel stays flagged and off the
// prediction on the onset's side, for at most window - 2 states. When a state then fits the
// received past without any flag, the offset is put to the test: the channel, its value now and
// its past since the onset less the onset's offset, must fit as well (a bias does: those are its
// clean values; a transient corruption followed by a clean value does not: the clean value less
// the offset is off). Then the offset persisted and is latched: subtracted from the channel from
// now on, its past rows since the onset included. A latched channel that is flagged while its
// value as received fits the prediction again is unlatched (it ended).
void RcfdRuntime::track_offsets(RuntimeState& st, const Eigen::Ref<const VecF>& obs, const GcanWorkspace& ws,
                                int count) const {
  const Gcan& g = gcan_;
  const int od = g.obs_dim(), rows = g.config().window - 1;
  auto missing = [&](int j) { return st.missing[static_cast<size_t>(j)] != 0; };
  auto strong_flag = [&](int j) {
    return ws.flags[static_cast<size_t>(j)] &&
           ws.scores(j) > kOnsetFactor * std::max(g.stats[static_cast<size_t>(j)].threshold, kThresholdFloor);
  };
  // the offset hypothesis of channel j (see above), judged where the state fits the received past:
  // its diagnosis is then st.ws, so st.feats_alt and st.ws_alt are free
  auto persists = [&](int j, int age) {
    if (&ws == &st.ws_alt) return false;
    st.feats_alt = st.feats;                                               // same size: no allocation
    for (int r = 0; r <= age + 1; ++r) st.feats_alt(r, j) -= st.onset(j);  // now, and the past rows since the onset
    g.predict(st.feats_alt, mask_full_, st.ws_alt);
    const float err = std::abs(st.ws_alt.pred(j) - st.feats_alt(0, j));
    return g.channel_score(j, err, st.ws_alt.dev(j)) <=
           std::max(g.stats[static_cast<size_t>(j)].threshold, kThresholdFloor);
  };
  int latched = 0, strong = 0;
  for (int j = 0; j < od; ++j) {
    const float raw = missing(j) ? 0.0f : corrected(st, obs, j) + st.bias(j);
    if (st.bias(j) != 0.0f && ws.flags[static_cast<size_t>(j)] && !missing(j) &&
        std::abs(raw - ws.pred(j)) < kOffsetEndFraction * std::abs(st.bias(j)))
      st.bias(j) = 0.0f;  // ended (this state's flag stands: it was judged with the offset removed)
    // the states since the onset, the newest rows of the window (this state follows them)
    const int age = std::min(st.onset_age[static_cast<size_t>(j)], rows - 1);
    if (st.onset(j) != 0.0f && count == 0 && st.bias(j) == 0.0f && !missing(j) && persists(j, age)) {
      st.bias(j) = st.onset(j);
      for (int r = 0; r <= age; ++r) st.past_obs(r, j) -= st.bias(j);
    }
    latched += st.bias(j) != 0.0f;
    strong += strong_flag(j);
  }
  const bool localised = latch_offsets_ && strong >= 1 && strong <= kMaxOnsetChannels && latched == 0;
  for (int j = 0; j < od; ++j) {
    int& age = st.onset_age[static_cast<size_t>(j)];
    if (localised && strong_flag(j) && !missing(j)) {
      st.onset(j) = corrected(st, obs, j) - ws.pred(j);
      age = 0;
      continue;
    }
    // a candidate waits while its channel stays flagged, off the prediction on the onset's side
    const float off = missing(j) ? 0.0f : corrected(st, obs, j) - ws.pred(j);
    const bool waits = latch_offsets_ && st.onset(j) != 0.0f && st.bias(j) == 0.0f && count > 0 && !missing(j) &&
                       ws.flags[static_cast<size_t>(j)] && off * st.onset(j) > 0.0f && age + 1 < rows;
    if (waits) {
      ++age;
    } else {
      st.onset(j) = 0.0f;
      age = 0;
    }
  }
}

void RcfdRuntime::write_output(const RuntimeState& st, const Eigen::Ref<const VecF>& obs, const MatF& feats,
                               const GcanWorkspace& ws, RuntimeOutput& out) const {
  const Gcan& g = gcan_;
  int flagged = 0;
  for (int j = 0; j < g.obs_dim(); ++j) {
    const bool offset = st.bias(j) != 0.0f;
    const bool flag = ws.flags[static_cast<size_t>(j)] || offset;
    out.scores(j) = ws.forced[static_cast<size_t>(j)] ? std::numeric_limits<float>::infinity() : ws.scores(j);
    out.flags[static_cast<size_t>(j)] = flag;
    flagged += flag;
    if (flag && (repair_ || !std::isfinite(obs(j))))
      out.repaired(j) =
          (ws.flags[static_cast<size_t>(j)] ? feats(0, j) : corrected(st, obs, j)) * g.scale_std(j) + g.scale_mean(j);
  }
  out.flagged = flagged;
}

void RcfdRuntime::shift_window(RuntimeState& st, const Eigen::Ref<const VecF>& obs, const MatF& feats,
                               const GcanWorkspace& ws, int count) const {
  const int od = gcan_.obs_dim(), w = gcan_.config().window;
  // newest past row first
  for (int r = w - 2; r >= 1; --r) {
    st.past_obs.row(r) = st.past_obs.row(r - 1);
    st.past_rep.row(r) = st.past_rep.row(r - 1);
  }
  // the window keeps the observation as received (a missing channel: its repair), the regime
  // the thresholds were calibrated in; feeding repairs back would let one false alarm breed
  // the next. The repaired copy is only the alternative past of the second opinion.
  for (int j = 0; j < od; ++j) {
    st.past_obs(0, j) = st.missing[static_cast<size_t>(j)] ? feats(0, j) : corrected(st, obs, j);
    st.past_rep(0, j) = ws.flags[static_cast<size_t>(j)] ? feats(0, j) : st.past_obs(0, j);
  }
  // rows of the window that hold a repair: this one (if flagged) and the older ones still inside
  st.past_repaired = count > 0 ? w - 1 : std::max(0, st.past_repaired - 1);
  ++st.filled;
}

void RcfdRuntime::act(RuntimeState& st, RuntimeOutput& out) const {
  st.norm = ((out.repaired - meta_.obs_mean).array() / meta_.obs_std.array()).matrix();
  if (disentangle_) {
    vae_.causal_features(st.norm, out.causal);
    actor_.act(out.causal, out.action);
  } else {
    out.causal = st.norm;
    actor_.act(st.norm, out.action);
  }
  for (int k = 0; k < out.action.size(); ++k)
    if (!std::isfinite(out.action(k))) out.action(k) = 0.0f;
  if (has_gcan_) set_last_action(st, out.action);
}

void RcfdRuntime::step(RuntimeState& st, const Eigen::Ref<const VecF>& obs, RuntimeOutput& out) const {
  const int od = static_cast<int>(meta_.obs_names.size());
  if (obs.size() != od) shape_error("RcfdRuntime::step observation", std::to_string(od) + " values", obs.size(), 1);
  out.repaired = obs;
  out.flagged = 0;
  std::fill(out.flags.begin(), out.flags.end(), 0);
  if (has_gcan_) {
    receive(st, obs);
    normalise(st, obs);
    bool alt = false;
    const int count = diagnose(st, obs, alt);
    const MatF& feats = alt ? st.feats_alt : st.feats;
    const GcanWorkspace& ws = alt ? st.ws_alt : st.ws;
    track_offsets(st, obs, ws, count);
    write_output(st, obs, feats, ws, out);
    shift_window(st, obs, feats, ws, count);
  } else {
    for (int j = 0; j < od; ++j)
      if (!std::isfinite(obs(j))) out.repaired(j) = meta_.obs_mean(j);
  }
  act(st, out);
}

void RcfdRuntime::set_last_action(RuntimeState& st, const Eigen::Ref<const VecF>& action) const {
  if (!has_gcan_) return;
  const int od = gcan_.obs_dim(), ad = gcan_.act_dim();
  if (action.size() != ad)
    shape_error("RcfdRuntime::set_last_action", std::to_string(ad) + " values", action.size(), 1);
  // called once per step after step(): a(t-1) becomes the newest row; a second call overwrites it
  if (st.last_action_step != st.filled) {
    for (int r = static_cast<int>(st.past_act.rows()) - 1; r >= 1; --r) st.past_act.row(r) = st.past_act.row(r - 1);
    st.last_action_step = st.filled;
  }
  for (int j = 0; j < ad; ++j)
    st.past_act(0, j) =
        std::clamp((action(j) - gcan_.scale_mean(od + j)) / gcan_.scale_std(od + j), -kFeatureClip, kFeatureClip);
}

}  // namespace rcfd
