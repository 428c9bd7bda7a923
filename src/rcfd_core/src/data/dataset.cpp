// rcfd_core: datasets.
#include "rcfd_core/data/dataset.h"

#include <algorithm>

namespace rcfd {

void Dataset::reset(int od, int ad, Eigen::Index capacity) {
  obs.resize(od, capacity);
  next_obs.resize(od, capacity);
  act.resize(ad, capacity);
  rew.resize(1, capacity);
  for (auto* v : {&terminal, &timeout}) {
    v->clear();
    v->reserve(static_cast<size_t>(capacity));
  }
  for (auto* v : {&episode, &step}) {
    v->clear();
    v->reserve(static_cast<size_t>(capacity));
  }
  n_ = 0;
}

void Dataset::push(const Eigen::Ref<const VecF>& o, const Eigen::Ref<const VecF>& a, float r,
                   const Eigen::Ref<const VecF>& o2, bool term, bool tout, uint32_t ep, uint32_t st) {
  if (n_ == 0 && obs.rows() == 0) {
    obs.resize(o.size(), 0);
    next_obs.resize(o.size(), 0);
    act.resize(a.size(), 0);
    rew.resize(1, 0);
  }
  if (o.size() != obs.rows() || o2.size() != obs.rows() || a.size() != act.rows())
    throw std::invalid_argument("Dataset::push: expected observation " + std::to_string(obs.rows()) + " and action " +
                                std::to_string(act.rows()) + " values, got " + std::to_string(o.size()) + " and " +
                                std::to_string(a.size()));
  if (n_ == obs.cols()) {
    const Eigen::Index cap = std::max<Eigen::Index>(1024, 2 * obs.cols());
    obs.conservativeResize(Eigen::NoChange, cap);
    next_obs.conservativeResize(Eigen::NoChange, cap);
    act.conservativeResize(Eigen::NoChange, cap);
    rew.conservativeResize(Eigen::NoChange, cap);
  }
  obs.col(n_) = o;
  next_obs.col(n_) = o2;
  act.col(n_) = a;
  rew(0, n_) = r;
  terminal.push_back(term);
  timeout.push_back(tout);
  episode.push_back(ep);
  step.push_back(st);
  ++n_;
}

void Dataset::shrink() {
  const Eigen::Index n = static_cast<Eigen::Index>(terminal.size());
  obs.conservativeResize(Eigen::NoChange, n);
  next_obs.conservativeResize(Eigen::NoChange, n);
  act.conservativeResize(Eigen::NoChange, n);
  rew.conservativeResize(Eigen::NoChange, n);
  n_ = n;
}

size_t Dataset::num_episodes() const {
  size_t n = 0;
  for (size_t i = 0; i < episode.size(); ++i)
    if (i == 0 || episode[i] != episode[i - 1]) ++n;
  return n;
}

std::vector<double> Dataset::episode_returns() const {
  std::vector<double> out;
  double ret = 0;
  for (size_t i = 0; i < episode.size(); ++i) {
    ret += rew(0, static_cast<Eigen::Index>(i));
    if (terminal[i] || timeout[i]) {
      out.push_back(ret);
      ret = 0;
    } else if (i + 1 < episode.size() && episode[i + 1] != episode[i]) {
      ret = 0;  // an episode cut without an end marker
    }
  }
  return out;
}

Dataset Dataset::select_episodes(const std::vector<uint32_t>& keep) const {
  Dataset d;
  d.info = info;
  d.obs.resize(obs.rows(), 0);
  d.next_obs.resize(obs.rows(), 0);
  d.act.resize(act.rows(), 0);
  d.rew.resize(1, 0);
  uint32_t new_ep = 0;
  for (size_t k = 0; k < keep.size(); ++k) {
    bool any = false;
    for (size_t i = 0; i < episode.size(); ++i) {
      if (episode[i] != keep[k]) continue;
      const auto c = static_cast<Eigen::Index>(i);
      d.push(obs.col(c), act.col(c), rew(0, c), next_obs.col(c), terminal[i], timeout[i], new_ep, step[i]);
      any = true;
    }
    if (any) ++new_ep;
  }
  d.shrink();
  return d;
}

}  // namespace rcfd
