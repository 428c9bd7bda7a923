// rcfd_core: an offline RL dataset of transitions (one per column), and its description.
#pragma once

#include <string>
#include <vector>

#include "rcfd_core/autodiff/tensor.h"

namespace rcfd {

struct DatasetInfo {
  std::string env;                             // "hopper", ...
  std::vector<std::string> observation_names;  // "<joint>/position", "<joint>/velocity"
  std::vector<std::string> action_names;
  std::vector<float> action_low, action_high;
  std::string producer;  // how the data was made (command line, seed)
};

struct Dataset {
  DatasetInfo info;
  MatF obs, act, rew, next_obs;  // obs_dim x N, act_dim x N, 1 x N, obs_dim x N
  std::vector<uint8_t> terminal, timeout;
  std::vector<uint32_t> episode, step;

  Eigen::Index size() const { return n_; }
  int obs_dim() const { return static_cast<int>(obs.rows()); }
  int act_dim() const { return static_cast<int>(act.rows()); }
  /// reserves room for n transitions of the given sizes and sets size() to 0
  void reset(int obs_dim, int act_dim, Eigen::Index capacity);
  /// appends one transition (grows geometrically)
  void push(const Eigen::Ref<const VecF>& o, const Eigen::Ref<const VecF>& a, float r, const Eigen::Ref<const VecF>& o2,
            bool term, bool tout, uint32_t ep, uint32_t st);
  /// drops unused capacity (call after the last push: then obs.cols() == size())
  void shrink();
  /// number of episodes (distinct episode ids)
  size_t num_episodes() const;
  /// returns of complete episodes (ended by terminal or timeout)
  std::vector<double> episode_returns() const;
  /// keeps only whole episodes whose index is in `keep` (sorted), renumbered from 0
  Dataset select_episodes(const std::vector<uint32_t>& keep) const;

 private:
  Eigen::Index n_ = 0;
};

}  // namespace rcfd
