// rcfd_core: the Decision Transformer's network.
#include "rcfd_core/nn/transformer.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>

#include "../autodiff/tape_internal.h"

namespace rcfd {

Var dropout(TapeF& t, Var x, double p, Rng* rng, MatF& mask) {
  if (!rng || p <= 0.0) return x;
  if (p >= 1.0) throw std::invalid_argument("dropout: probability must be below 1, got " + std::to_string(p));
  const MatF& X = t.value(x);
  mask.resize(X.rows(), X.cols());
  const float keep = static_cast<float>(1.0 / (1.0 - p));
  // one draw of the engine seeds a SplitMix64 stream (Steele et al. 2014) for the mask: two
  // elements per 64-bit output, each dropped when its 32 bits fall below p * 2^32 (the engine per
  // element was a tenth of a Decision Transformer step). Pair k takes the stream's output k + 1,
  // a function of k alone: the loop carries no state (it vectorises) and large masks are drawn in
  // ranges of pairs on the engine's threads with the same bits
  const auto drop_below = static_cast<uint64_t>(std::ldexp(p, 32));
  float* m = mask.data();
  const Eigen::Index size = mask.size(), pairs = (size + 1) / 2;
  const uint64_t seed = rng->next();
  auto output = [seed](Eigen::Index k) {
    uint64_t bits = seed + static_cast<uint64_t>(k + 1) * 0x9e3779b97f4a7c15ull;
    bits = (bits ^ (bits >> 30)) * 0xbf58476d1ce4e5b9ull;
    bits = (bits ^ (bits >> 27)) * 0x94d049bb133111ebull;
    return bits ^ (bits >> 31);
  };
  auto draw = [m, size, keep, drop_below, output](Eigen::Index k0, Eigen::Index k1) {
    const Eigen::Index whole = std::min(k1, size / 2);
    for (Eigen::Index k = k0; k < whole; ++k) {
      const uint64_t bits = output(k);
      m[2 * k] = (bits & 0xffffffffu) < drop_below ? 0.0f : keep;
      m[2 * k + 1] = (bits >> 32) < drop_below ? 0.0f : keep;
    }
    if (whole < k1) m[2 * whole] = (output(whole) & 0xffffffffu) < drop_below ? 0.0f : keep;  // odd size
  };
  // ranges of pairs as the tape splits coefficient-wise work (two coefficients per pair)
  tape_detail::for_column_chunks(2, pairs, [&draw](Eigen::Index k0, Eigen::Index n) { draw(k0, k0 + n); });
  return t.mul(x, t.constant(mask));
}

namespace {

void normal_init(MatF& m, Rng& rng) { rng.fill_normal(m, 0.0, 0.02); }

void init_linear(Linear& l, Rng& rng) {
  normal_init(l.weight.value, rng);
  l.bias.value.setZero();
}

// the next dropout mask buffer of this forward pass
MatF& mask_at(std::deque<MatF>& masks, size_t& next) {
  if (next == masks.size()) masks.emplace_back();
  return masks[next++];
}

}  // namespace

TransformerBlock::TransformerBlock(const std::string& name, int dim, int heads)
    : dim_(dim),
      heads_(heads),
      ln1_(name + ".ln1", dim),
      ln2_(name + ".ln2", dim),
      qkv_(name + ".qkv", dim, 3 * dim),
      proj_(name + ".proj", dim, dim),
      fc_(name + ".fc", dim, 4 * dim),
      out_(name + ".out", 4 * dim, dim) {
  if (heads < 1 || dim % heads != 0)
    throw std::invalid_argument("transformer: embed " + std::to_string(dim) + " is not a multiple of heads " +
                                std::to_string(heads));
}

void TransformerBlock::init(Rng& rng) {
  for (Linear* l : {&qkv_, &proj_, &fc_, &out_}) init_linear(*l, rng);
}

Var TransformerBlock::forward(TapeF& t, Var x, int tokens, double residual_dropout, Rng* rng, std::deque<MatF>& masks,
                              size_t& next_mask) {
  Var h = ln1_.forward(t, x);
  Var qkv = qkv_.forward(t, h);
  Var att = t.causal_attention(t.slice_rows(qkv, 0, dim_), t.slice_rows(qkv, dim_, dim_),
                               t.slice_rows(qkv, 2 * dim_, dim_), heads_, tokens);
  x = t.add(x, dropout(t, proj_.forward(t, att), residual_dropout, rng, mask_at(masks, next_mask)));
  Var m = out_.forward(t, t.gelu(fc_.forward(t, ln2_.forward(t, x))));
  return t.add(x, dropout(t, m, residual_dropout, rng, mask_at(masks, next_mask)));
}

void TransformerBlock::collect(ParamList& out) {
  ln1_.collect(out);
  qkv_.collect(out);
  proj_.collect(out);
  ln2_.collect(out);
  fc_.collect(out);
  out_.collect(out);
}

DecisionTransformerNet::DecisionTransformerNet(const std::string& name, const DecisionTransformerConfig& cfg)
    : cfg_(cfg),
      state_emb_(name + ".state_emb", cfg.obs_dim, cfg.embed),
      action_emb_(name + ".action_emb", cfg.act_dim, cfg.embed),
      return_emb_(name + ".return_emb", 1, cfg.embed),
      timestep_emb_(name + ".timestep_emb", cfg.embed, cfg.max_steps + cfg.context),
      emb_norm_(name + ".emb_norm", cfg.embed),
      out_norm_(name + ".out_norm", cfg.embed),
      action_head_(name + ".action_head", cfg.embed, cfg.act_dim) {
  if (cfg.obs_dim < 1 || cfg.act_dim < 1 || cfg.embed < 1 || cfg.layers < 1 || cfg.context < 1 || cfg.max_steps < 1)
    throw std::invalid_argument(
        "decision transformer: obs_dim, act_dim, embed, layers, context and max_steps must "
        "be positive");
  for (int i = 0; i < cfg.layers; ++i) blocks_.emplace_back(name + ".block" + std::to_string(i), cfg.embed, cfg.heads);
  if (cfg.reward_head) {
    reward_fc_ = Linear(name + ".reward_fc", cfg.embed, cfg.embed);
    reward_out_ = Linear(name + ".reward_out", cfg.embed, 1);
  }
}

void DecisionTransformerNet::init(Rng& rng) {
  for (Linear* l : {&state_emb_, &action_emb_, &return_emb_, &action_head_}) init_linear(*l, rng);
  normal_init(timestep_emb_.value, rng);
  for (auto& b : blocks_) b.init(rng);
  if (cfg_.reward_head) {
    init_linear(reward_fc_, rng);
    init_linear(reward_out_, rng);
  }
}

DecisionTransformerNet::Output DecisionTransformerNet::forward(TapeF& t, Var rtg, Var states, Var actions,
                                                               const std::vector<int>& timesteps, int len, Rng* rng) {
  const Eigen::Index n = t.value(states).cols();
  if (len < 1 || len > cfg_.context || n % len != 0 || static_cast<Eigen::Index>(timesteps.size()) != n ||
      t.value(rtg).cols() != n || t.value(actions).cols() != n)
    throw std::invalid_argument(
        "decision transformer: " + std::to_string(n) + " steps in sequences of " + std::to_string(len) + " (context " +
        std::to_string(cfg_.context) + ") with " + std::to_string(timesteps.size()) + " timesteps, " +
        std::to_string(t.value(rtg).cols()) + " returns and " + std::to_string(t.value(actions).cols()) + " actions");
  const int table = static_cast<int>(timestep_emb_.value.cols());
  steps_.resize(timesteps.size());
  for (size_t i = 0; i < timesteps.size(); ++i) steps_[i] = std::clamp(timesteps[i], 0, table - 1);
  Var pos = t.gather_cols(t.param(timestep_emb_), steps_);
  Var r = t.add(return_emb_.forward(t, rtg), pos);
  Var s = t.add(state_emb_.forward(t, states), pos);
  Var a = t.add(action_emb_.forward(t, actions), pos);
  // interleave: token 3t + k of sequence b is stream k's column b*len + t
  const Eigen::Index seqs = n / len;
  order_.resize(static_cast<size_t>(3 * n));
  state_tokens_.resize(static_cast<size_t>(n));
  action_tokens_.resize(static_cast<size_t>(n));
  for (Eigen::Index b = 0; b < seqs; ++b)
    for (int i = 0; i < len; ++i) {
      const Eigen::Index col = b * len + i, tok = b * 3 * len + 3 * i;
      for (int k = 0; k < 3; ++k) order_[static_cast<size_t>(tok + k)] = static_cast<int>(k * n + col);
      state_tokens_[static_cast<size_t>(col)] = static_cast<int>(tok + 1);
      action_tokens_[static_cast<size_t>(col)] = static_cast<int>(tok + 2);
    }
  size_t next_mask = 0;
  Var x = t.gather_cols(t.concat_cols({r, s, a}), order_);
  x = dropout(t, emb_norm_.forward(t, x), cfg_.embedding_dropout, rng, mask_at(masks_, next_mask));
  for (auto& b : blocks_) x = b.forward(t, x, 3 * len, cfg_.residual_dropout, rng, masks_, next_mask);
  x = dropout(t, out_norm_.forward(t, x), cfg_.prediction_dropout, rng, mask_at(masks_, next_mask));
  Output out;
  out.action = t.tanh(action_head_.forward(t, t.gather_cols(x, state_tokens_)));
  if (cfg_.reward_head)
    out.reward = reward_out_.forward(t, t.gelu(reward_fc_.forward(t, t.gather_cols(x, action_tokens_))));
  return out;
}

void DecisionTransformerNet::collect(ParamList& out) {
  state_emb_.collect(out);
  action_emb_.collect(out);
  return_emb_.collect(out);
  out.push_back(&timestep_emb_);
  emb_norm_.collect(out);
  for (auto& b : blocks_) b.collect(out);
  out_norm_.collect(out);
  action_head_.collect(out);
  if (cfg_.reward_head) {
    reward_fc_.collect(out);
    reward_out_.collect(out);
  }
}

}  // namespace rcfd
