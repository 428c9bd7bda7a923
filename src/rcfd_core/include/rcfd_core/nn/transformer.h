// rcfd_core: the Decision Transformer's network (Chen et al. 2021, in CORL's and RDT's layout): a
// GPT of pre-LayerNorm blocks over interleaved (return-to-go, state, action) tokens.
//
// Layout: one token per column. A batch of B sequences of `len` steps enters as B*len columns
// per stream (sequence b in columns [b*len, (b+1)*len)); inside the network each sequence is
// 3*len tokens in the order R_0, s_0, a_0, R_1, s_1, a_1, ...
#pragma once

#include <deque>
#include <string>
#include <vector>

#include "rcfd_core/nn/layers.h"

namespace rcfd {

/// y = x * mask / (1 - p) with mask ~ Bernoulli(1 - p) drawn from rng; x itself when rng is null
/// (evaluation) or p is 0. `mask` is the caller's buffer (kept for the step).
Var dropout(TapeF& t, Var x, double p, Rng* rng, MatF& mask);

struct DecisionTransformerConfig {
  int obs_dim = 0, act_dim = 0;
  int embed = 128;       // token width
  int layers = 3;        // transformer blocks
  int heads = 1;         // attention heads (embed must be a multiple)
  int context = 20;      // K: steps per sequence (3K tokens)
  int max_steps = 1000;  // the longest episode: the timestep table has max_steps + context rows
  double embedding_dropout = 0.1;
  double residual_dropout = 0.1;
  double prediction_dropout = 0.0;  // after the final LayerNorm (RDT: 0.1)
  bool reward_head = false;         // RDT: predict r_t from the action token of step t
};

/// One pre-LN block: x + drop(attn(ln1(x))), then + drop(mlp(ln2(x))), the MLP 4x wide with GELU.
class TransformerBlock {
 public:
  TransformerBlock() = default;
  TransformerBlock(const std::string& name, int dim, int heads);
  void init(Rng& rng);
  /// x: dim x (B*tokens); `rng` null: no dropout
  Var forward(TapeF& t, Var x, int tokens, double residual_dropout, Rng* rng, std::deque<MatF>& masks,
              size_t& next_mask);
  void collect(ParamList& out);

 private:
  int dim_ = 0, heads_ = 1;
  LayerNorm ln1_, ln2_;
  Linear qkv_, proj_, fc_, out_;
};

class DecisionTransformerNet {
 public:
  DecisionTransformerNet() = default;
  DecisionTransformerNet(const std::string& name, const DecisionTransformerConfig& cfg);
  /// GPT-2's init as CORL's DT: linear weights and embeddings N(0, 0.02), biases 0, norms 1/0
  void init(Rng& rng);
  struct Output {
    Var action;  // act_dim x (B*len): tanh of the state tokens' head (the action of step t)
    Var reward;  // 1 x (B*len): the action tokens' reward head (RDT), Var{-1} without one
  };
  /// rtg: 1 x (B*len) (scaled returns-to-go), states: obs_dim x (B*len) (normalised), actions:
  /// act_dim x (B*len), timesteps: B*len step indices (clamped to the table). `rng` null:
  /// evaluation (no dropout).
  Output forward(TapeF& t, Var rtg, Var states, Var actions, const std::vector<int>& timesteps, int len,
                 Rng* rng = nullptr);
  void collect(ParamList& out);
  const DecisionTransformerConfig& config() const { return cfg_; }

 private:
  DecisionTransformerConfig cfg_;
  Linear state_emb_, action_emb_, return_emb_;
  ParamF timestep_emb_;  // embed x (max_steps + context)
  LayerNorm emb_norm_, out_norm_;
  std::vector<TransformerBlock> blocks_;
  Linear action_head_, reward_fc_, reward_out_;
  std::vector<int> order_, state_tokens_, action_tokens_, steps_;
  std::deque<MatF> masks_;  // dropout masks (a deque: the tape refers to them)
};

}  // namespace rcfd
