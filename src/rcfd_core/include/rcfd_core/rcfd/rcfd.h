// rcfd_core: RCFD (Robust offline RL through Causal Feature Disentanglement), sections 4.1, 4.2
// and 4.4 of the paper; the GCAN of section 4.3 is in gcan.h.
//
// CausalVAE (4.1). The encoder q(eps, n | s) gives Gaussian exogenous factors eps and non-causal
// features n (both `latent` wide); the SCM layer turns eps into causal features
// c = (I - A^T)^-1 eps with a learned adjacency A; the decoder g(c, n) rebuilds s. With a Gaussian
// decoder of unit variance the negative ELBO of equations (8)-(9) is
//   0.5 ||s - g(c, n)||^2 + kl_weight (KL(q(eps|s) || N(0, I)) + KL(q(n|s) || N(0, I))),
// the KL factorised over c and n (the SCM map is invertible and linear, so KL on c under the
// prior (I - A^T)^-1 N(0, I) equals KL on eps), plus CausalVAE's acyclicity terms
// 3 h(A) + 0.5 h(A)^2, h(A) = tr((I + A.A/m)^m) - m (the fact sheet's code weights).
// phi(s), the causal feature the policy and the losses use, is (I - A^T)^-1 mean(eps | s).
//
// Perturbation (4.2). For the first P = round(p B) samples of each (random) batch:
// n~ = n + N(0, sigma^2 I), s~ = g(c, n~); L_cause = mean(1 - cos(phi(s), phi(s~))) (cause_loss);
// L_contrastive = InfoNCE with temperature tau (info_nce): the positive of s_t is its own s~_t,
// the negatives the batch's other states s_k, k != t, which are draws from the dataset as the
// paper's negative set N is.
//
// Objective (4.4). J = L_BC + l_cause L_cause + l_contrastive L_contrastive + l_vae L_VAE
// + l_consistency L_consistency. Two schedules: `joint` (joint.h) trains the GCAN inside J, its
// repair of each batch's states differentiable into the encoder's input, so every term reaches
// the GCAN and l_consistency weighs them; `staged` trains the GCAN alone first (its loss then
// shares no parameter with the rest, and Adam cancels l_consistency), repairs the log once, and
// trains the rest on the repaired log. L_BC is IQL's advantage-weighted behaviour
// cloning of the policy pi(phi(s)), the weights from IQL value learning on the repaired states
// (the paper builds on the IQL code; plain BC is the option `awr: false`). The paper's J has no
// ELBO term, yet section 4.1 trains the encoder by the ELBO: l_vae (default 1) makes that
// explicit.
//
// Beyond the paper, all off by default: l_independence HSIC(phi(s), mean n);
// l_dynamics ||f(phi(s), a) - (s', r)||^2; CausalVAE's mask layer (Yang et al., 2021, its eq. 5
// and l_m): the decoder reads c^ = g(A o c) + eps, g_i a small ELU net of c masked by i's
// parents (column i of A), and l_mask = ||c - g(A o c)||^2; and a conditional prior for the next
// state's exogenous factors, p(eps' | phi(s), a) (CausalVAE's and iVAE's p(z | u) with
// u = (phi(s), a), the label-free auxiliary variable a log offers), in the next state's own negative
// ELBO 0.5 ||s' - g(c', n')||^2 + kl_weight (KL(q(eps' | s') || p(eps' | phi(s), a)) + KL(q(n' | s')
// || N(0, I))): what the past predicts of s' is cheap in c', what it does not costs as much in
// either, which the paper's n (corruption-sensitive, unpredictable) should take. The
// dynamics head, the mask nets and the prior are trained with the rest and are not part of the
// served bundle.
//
// Ablations (Figure 3): disentangle = false (the policy acts on s; no VAE, no perturbation),
// perturbation = false (l_cause = l_contrastive = 0), gcan = false (no diagnosis or repair).
#pragma once

#include <memory>

#include "rcfd_core/algorithms/iql.h"
#include "rcfd_core/rcfd/gcan.h"
#include "rcfd_core/rcfd/joint.h"

namespace rcfd {

struct RcfdConfig {
  IqlConfig iql;   // value learning (its actor is not trained)
  int latent = 8;  // size of c and of n
  std::vector<int> encoder_hidden = {128, 128};
  std::vector<int> decoder_hidden = {128, 128};
  std::vector<int> actor_hidden = {256, 256};
  double lr = 3e-4;
  double lambda_cause = 0.5, lambda_contrastive = 0.5, lambda_vae = 1.0;
  double kl_weight = 0.1;
  // disentanglement terms beyond the paper's (measured in docs/results/rcfd.md): the
  // Hilbert-Schmidt independence criterion between phi(s) and the mean of n over the batch's
  // first `hsic_samples` states, and a dynamics head f(phi(s), a) -> (s', r) that ties c to the
  // dynamics; 0 = off
  double lambda_independence = 0.0;
  double lambda_dynamics = 0.0;
  int hsic_samples = 128;
  // A capacity target for n (Burgess et al., "Understanding disentangling in beta-VAE", 2018):
  // lambda_capacity (KL(q(n|s) || N(0, I)) - n_capacity)^2 keeps n carrying about n_capacity nats
  // about s, so that independence terms cannot be met by n holding nothing (not in the paper)
  double lambda_capacity = 0.0;
  double n_capacity = 0.0;
  // VICReg's variance term on phi(s) and the mean of n (variance_floor), against the collapse an
  // independence term rewards (not in the paper); 0 = off
  double lambda_variance = 0.0;
  std::vector<int> dynamics_hidden = {128};
  // CausalVAE's mask layer and its l_m weight (0 = off: the decoder reads c), the nets' hidden layers
  double lambda_mask = 0.0;
  std::vector<int> mask_hidden = {32};
  // the weight of the next state's negative ELBO under the conditional prior (0 = off), its net's
  // hidden layers
  double lambda_conditional_prior = 0.0;
  std::vector<int> prior_hidden = {128};
  double intervention_prob = 0.2, intervention_noise = 0.1, temperature = 0.1;
  bool disentangle = true, perturbation = true, gcan = true, awr = true;
  bool action_check = true;  // offline repair may judge actions by inverse dynamics (gcan.h, ActionCheck)
  // ... also without duplicates, where the GCAN flags neither state of the transition (repair.h)
  bool action_check_without_duplicates = true;
  /// whether the offline repair lets the action check judge actions (repair_dataset's action_check)
  bool repair_action_check() const { return action_check && (gcan_cfg.duplicates || action_check_without_duplicates); }
  // the schedule of the GCAN (joint.h): inside J (true) or trained alone first (false); joint
  // repairs the log after gcan_cfg.steps steps and then every joint_repair_every steps
  bool joint = false;
  int64_t joint_repair_every = 4000;
  // joint: whether the losses of the encoder's input (the VAE's, L_cause, L_contrastive, L_BC)
  // reach the GCAN through its repair of the flagged channels (true, J as one objective) or the
  // GCAN learns from L_consistency alone (false)
  bool joint_input_gradient = true;
  GcanConfig gcan_cfg;  // includes lambda_consistency, and `duplicates`: whether the GCAN's
                        // training set, calibration and the offline repair use the two
                        // logged copies of each state (off: nothing does)
};

/// The CausalVAE encoder, SCM layer and decoder.
class CausalVae {
 public:
  CausalVae() = default;
  CausalVae(int obs_dim, int latent, const std::vector<int>& enc_hidden, const std::vector<int>& dec_hidden);
  void init(Rng& rng);
  void collect(ParamList& out);
  int latent() const { return m_; }

  struct Encoded {
    Var mu_eps, logvar_eps, mu_n, logvar_n;
    Var phi;  // (I - A^T)^-1 mu_eps: the causal features
  };
  Encoded encode(TapeF& t, Var s);
  /// c from eps through the SCM layer
  Var scm(TapeF& t, Var eps);
  Var decode(TapeF& t, Var c, Var n);
  /// h(A) = tr((I + A.A/m)^m) - m over A's off-diagonal entries (dag.h)
  Var dag_penalty(TapeF& t);
  /// phi(s) for one normalised observation (allocation-free after the first call; uses the
  /// inverse cached by refresh())
  void causal_features(const Eigen::Ref<const VecF>& s, Eigen::Ref<VecF> c) const;
  /// also returns the mean of n
  void features(const Eigen::Ref<const VecF>& s, Eigen::Ref<VecF> c, Eigen::Ref<VecF> n) const;
  /// recomputes (I - A^T)^-1 after A changed
  void refresh();
  /// How much the decoder's output moves with n: the mean over the columns s of `states` and over
  /// the latent directions k of ||g(c, n + delta e_k) - g(c, n)|| / delta, at the encoder's means.
  /// 0 when the decoder ignores n (then counterfactual states equal the state, and L_cause and
  /// InfoNCE are met for nothing).
  double decoder_sensitivity_to_n(const MatF& states, double delta = 0.1) const;
  ParamF& adjacency() { return a_; }
  /// 1 off the diagonal, 0 on it (A's self-loops are not edges)
  const MatF& off_diagonal_mask() const { return offdiag_; }
  Mlp& encoder() { return enc_; }
  const Mlp& encoder() const { return enc_; }
  /// (I - A^T)^-1 of the SCM layer: c = scm_inverse() * eps
  const MatF& scm_inverse() const { return inv_; }
  Mlp& decoder() { return dec_; }

 private:
  int obs_dim_ = 0, m_ = 0;
  Mlp enc_, dec_;
  ParamF a_;
  MatF eye_, offdiag_, inv_;
  mutable VecF enc_out_;
};

/// L_cause of section 4.2: mean over columns of 1 - cos(phi_j, phi_cf_j), phi and phi_cf m x P.
Var cause_loss(TapeF& t, Var phi, Var phi_cf);

/// InfoNCE of section 4.2 on L2-normalised features z = phi / ||phi||:
///   -mean_j log( exp(z_j . z~_j / tau) / (exp(z_j . z~_j / tau) + sum_k exp(z_j . zn_k / tau)) )
/// anchors phi(s_j) and positives phi(s~_j) m x P, negatives phi(s_k) m x K. The denominator
/// holds the positive beside the K negatives (Oord et al.'s form, a (K + 1)-way classification,
/// never below 0; the paper's formula writes the negatives only). exclude (K x P, or empty) is
/// added to the negatives' similarities: 0 keeps negative k for anchor j, kInfoNceExcluded leaves
/// it out (info_nce_self_exclusion: the anchor itself).
Var info_nce(TapeF& t, Var anchors, Var positives, Var negatives, const MatF& exclude, double temperature);

/// HSIC(x, y) = tr(K H L H) / N^2 (Gretton et al., 2005, the biased estimator) for the columns
/// of x and y (N samples each), Gaussian kernels exp(-d^2 / (2 h^2)) with h^2 the median squared
/// distance (computed from the values, no gradient through it). 0 when x and y are independent
/// (in the limit); differentiable in x and y. `centre` is the N x N matrix I - 1/N (caller kept).
Var hsic(TapeF& t, Var x, Var y, const MatF& centre);

/// VICReg's variance term (Bardes, Ponce and LeCun, ICLR 2022): the mean over the rows j of x
/// (features x samples) of relu(1 - sqrt(var_j + 1e-4)), var_j over the columns. 0 once every
/// feature's batch standard deviation is at least 1; it stops features from collapsing to a
/// constant, which an independence term alone rewards.
Var variance_floor(TapeF& t, Var x);
constexpr Real kInfoNceExcluded = Real(-1e4);  // far below any |z . z'| <= 1: exp() of it is 0
/// K x P: kInfoNceExcluded at (j, j), 0 elsewhere (negatives are the batch, anchors its first P)
MatF info_nce_self_exclusion(Eigen::Index K, Eigen::Index P);

class RcfdAlgorithm : public OfflineAlgorithm {
 public:
  RcfdAlgorithm(const RcfdConfig& cfg, uint64_t seed);
  const char* name() const override { return "rcfd"; }
  std::map<std::string, double> update(const Batch& b) override;
  void act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const override;
  ParamList actor_params() override;  // encoder, SCM, decoder and actor
  ParamList state_params() override;
  std::vector<Adam*> optimizers() override;
  int64_t steps() const override { return iql_.steps(); }
  /// also refreshes the SCM inverse (called after a checkpoint is loaded)
  /// (and, in the joint schedule, repairs the log again with the loaded GCAN)
  void set_steps(int64_t s) override;
  const char* policy_kind() const override { return "rcfd"; }
  std::vector<int> actor_hidden() const override { return cfg_.actor_hidden; }
  /// the GCAN that diagnoses and repairs the served policy's observations (none: no repair)
  void set_diagnoser(std::shared_ptr<const Gcan> gcan) { gcan_ = std::move(gcan); }
  /// the joint schedule: the GCAN trained inside J (also the served diagnoser)
  void set_joint(std::shared_ptr<JointGcan> j);
  JointGcan* joint() { return joint_.get(); }
  bool has_diagnoser() const override { return gcan_ != nullptr; }
  /// encoder, SCM, decoder, policy and the GCAN with its calibration (make_rcfd_bundle)
  Bundle make_bundle(const PolicyMeta& meta, const std::map<std::string, std::string>& extra) override;
  const RcfdConfig& config() const { return cfg_; }
  CausalVae& vae() { return vae_; }
  /// the IQL value learning whose advantages weight L_BC
  Iql& value_learner() { return iql_; }
  /// call after loading parameters (refreshes the SCM inverse)
  void refresh() { vae_.refresh(); }
  /// the mask layer's g(A o c) for causal features c (m x B): row i is g_i of c masked by i's
  /// parents, the entries A_ji of column i (lambda_mask > 0)
  Var mask_parents(TapeF& t, Var c);

 private:
  RcfdConfig cfg_;
  uint64_t seed_;
  Rng rng_;  // reseeded from (seed, step) every update, so a resumed run draws the same noise
  Iql iql_;
  CausalVae vae_;
  DeterministicTanhPolicy actor_;
  ParamList rep_params_;
  Adam opt_;
  TapeF tape_;
  Mlp dynamics_;  // f(phi(s), a) -> (s', r), training only (not in the bundle)
  Mlp mask_;      // the mask layer's g_i, one member per component of c, training only
  Mlp prior_;     // (phi(s), a) -> mean and log-variance of eps', training only
  MatF xi_eps_, xi_n_, xi_pert_, xi_next_, self_mask_, hsic_centre_, dyn_target_;
  mutable VecF c_;
  std::shared_ptr<const Gcan> gcan_;
  std::shared_ptr<JointGcan> joint_;
  // whether the joint schedule repairs the log before the update that follows `done` updates
  bool repair_due(int64_t done) const;
  // the step of J on encoder, SCM, decoder, actor (and the joint GCAN) for batch b (rb: as the
  // critics see it), update `step`; run beside the critics' backward pass (Iql::update)
  void representation_step(const Batch& b, const Batch& rb, int64_t step, std::map<std::string, double>& out);
  Batch joint_batch_;  // the batch as the latest repair has it (the critics' data)
};

}  // namespace rcfd
