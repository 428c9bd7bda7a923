// rcfd_core: CausalVAE and the RCFD training step (see rcfd.h).
#include "rcfd_core/rcfd/rcfd.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "rcfd_core/autodiff/seed.h"
#include "rcfd_core/rcfd/dag.h"
#include "rcfd_core/rcfd/runtime.h"

namespace rcfd {

CausalVae::CausalVae(int obs_dim, int latent, const std::vector<int>& enc_hidden, const std::vector<int>& dec_hidden)
    : obs_dim_(obs_dim),
      m_(latent),
      enc_("vae.encoder", MlpConfig{obs_dim, enc_hidden, 4 * latent, Activation::kRelu, Activation::kNone, false, 1}),
      dec_("vae.decoder", MlpConfig{2 * latent, dec_hidden, obs_dim, Activation::kRelu, Activation::kNone, false, 1}),
      a_("vae.scm_adjacency", latent, latent) {
  if (obs_dim <= 0 || latent <= 0) throw std::invalid_argument("CausalVAE: obs_dim and latent must be positive");
  eye_ = MatF::Identity(latent, latent);
  offdiag_ = off_diagonal(latent);
  inv_ = eye_;
  enc_out_.resize(4 * latent);
}

void CausalVae::init(Rng& rng) {
  enc_.init(rng);
  dec_.init(rng);
  a_.value.setZero();  // an empty graph is a DAG: h(0) = 0
  refresh();
}

void CausalVae::collect(ParamList& out) {
  enc_.collect(out);
  dec_.collect(out);
  out.push_back(&a_);
}

CausalVae::Encoded CausalVae::encode(TapeF& t, Var s) {
  Var e = enc_.forward(t, s);
  Encoded r;
  r.mu_eps = t.slice_rows(e, 0, m_);
  r.logvar_eps = t.clamp(t.slice_rows(e, m_, m_), Real(-10), Real(4));
  r.mu_n = t.slice_rows(e, 2 * m_, m_);
  r.logvar_n = t.clamp(t.slice_rows(e, 3 * m_, m_), Real(-10), Real(4));
  r.phi = scm(t, r.mu_eps);
  return r;
}

Var CausalVae::scm(TapeF& t, Var eps) {
  // c = (I - A^T)^-1 eps, A without self-loops
  return t.solve(t.sub(t.constant(eye_), t.transpose(t.mul(t.param(a_), t.constant(offdiag_)))), eps);
}

Var CausalVae::decode(TapeF& t, Var c, Var n) { return dec_.forward(t, t.concat_rows({c, n})); }

Var CausalVae::dag_penalty(TapeF& t) { return rcfd::dag_penalty(t, t.param(a_), offdiag_, eye_); }

void CausalVae::refresh() {
  const MatF M = eye_ - a_.value.cwiseProduct(offdiag_).transpose();
  inv_ = M.inverse();
}

void CausalVae::causal_features(const Eigen::Ref<const VecF>& s, Eigen::Ref<VecF> c) const {
  enc_.infer(s, enc_out_);
  c.noalias() = inv_ * enc_out_.head(m_);
}

void CausalVae::features(const Eigen::Ref<const VecF>& s, Eigen::Ref<VecF> c, Eigen::Ref<VecF> n) const {
  enc_.infer(s, enc_out_);
  c.noalias() = inv_ * enc_out_.head(m_);
  n = enc_out_.segment(2 * m_, m_);
}

double CausalVae::decoder_sensitivity_to_n(const MatF& states, double delta) const {
  if (states.rows() != obs_dim_ || states.cols() == 0)
    shape_error("decoder sensitivity states", std::to_string(obs_dim_) + " rows", states.rows(), states.cols());
  VecF c(m_), n(m_), in(2 * m_), base(obs_dim_), moved(obs_dim_);
  double acc = 0;
  for (Eigen::Index i = 0; i < states.cols(); ++i) {
    features(states.col(i), c, n);
    in << c, n;
    dec_.infer(in, base);
    for (int k = 0; k < m_; ++k) {
      in(m_ + k) += static_cast<Real>(delta);
      dec_.infer(in, moved);
      in(m_ + k) = n(k);
      acc += (moved - base).norm() / delta;
    }
  }
  return acc / static_cast<double>(states.cols() * m_);
}

Var cause_loss(TapeF& t, Var phi, Var phi_cf) {
  return t.mean(t.add_scalar(t.scale(t.cosine_similarity(phi, phi_cf), Real(-1)), Real(1)));
}

Var info_nce(TapeF& t, Var anchors, Var positives, Var negatives, const MatF& exclude, double temperature) {
  const auto& a = t.value(anchors);
  const auto& p = t.value(positives);
  const auto& n = t.value(negatives);
  if (p.rows() != a.rows() || p.cols() != a.cols() || n.rows() != a.rows())
    shape_error("InfoNCE positives/negatives",
                shape_str(a.rows(), a.cols()) + " and " + std::to_string(a.rows()) + " rows", n.rows(), n.cols());
  if (exclude.size() != 0 && (exclude.rows() != n.cols() || exclude.cols() != a.cols()))
    shape_error("InfoNCE exclude", shape_str(n.cols(), a.cols()), exclude.rows(), exclude.cols());
  if (!(temperature > 0)) throw std::invalid_argument("InfoNCE: temperature must be positive");
  Var za = t.l2_normalize(anchors), zp = t.l2_normalize(positives), zn = t.l2_normalize(negatives);
  Var pos = t.colwise_sum(t.mul(za, zp));   // 1 x P
  Var neg = t.matmul(t.transpose(zn), za);  // K x P
  if (exclude.size() != 0) neg = t.add(neg, t.constant(exclude));
  Var logits = t.scale(t.concat_rows({pos, neg}), static_cast<Real>(1.0 / temperature));
  return t.scale(t.mean(t.slice_rows(t.log_softmax(logits), 0, 1)), Real(-1));
}

namespace {
// Gaussian kernel matrix of the columns of x, bandwidth from the median squared distance
Var rbf_kernel(TapeF& t, Var x) {
  const MatF& xv = t.value(x);
  const Eigen::Index N = xv.cols();
  Var sq = t.colwise_sum(t.square(x));                 // 1 x N
  Var rows = t.matmul(t.input(MatF::Ones(N, 1)), sq);  // N x N, entry (i, j) = |x_j|^2 (input: copied)
  Var gram = t.matmul(t.transpose(x), x);              // x_i . x_j
  Var d2 = t.sub(t.add(rows, t.transpose(rows)), t.scale(gram, Real(2)));
  // the median of the off-diagonal squared distances, as a constant
  const MatF& dv = t.value(d2);
  std::vector<Real> off;
  off.reserve(static_cast<size_t>(N * (N - 1) / 2));
  for (Eigen::Index j = 0; j < N; ++j)
    for (Eigen::Index i = 0; i < j; ++i) off.push_back(std::max(dv(i, j), Real(0)));
  std::nth_element(off.begin(), off.begin() + static_cast<std::ptrdiff_t>(off.size() / 2), off.end());
  const Real h2 = std::max(off[off.size() / 2], Real(1e-6));
  return t.exp(t.scale(t.relu(d2), Real(-0.5) / h2));  // relu: rounding can make d2 slightly negative
}
}  // namespace

Var hsic(TapeF& t, Var x, Var y, const MatF& centre) {
  const Eigen::Index N = t.value(x).cols();
  if (t.value(y).cols() != N || centre.rows() != N || centre.cols() != N || N < 2)
    shape_error("HSIC samples", shape_str(N, N) + " centring", centre.rows(), centre.cols());
  Var k = rbf_kernel(t, x), l = rbf_kernel(t, y);
  Var hc = t.constant(centre);
  Var khh = t.matmul(hc, t.matmul(k, hc));
  return t.scale(t.sum(t.mul(khh, l)), static_cast<Real>(1.0 / (static_cast<double>(N) * static_cast<double>(N))));
}

Var variance_floor(TapeF& t, Var x) {
  if (t.value(x).cols() < 2) shape_error("variance floor samples", "at least 2 columns", t.value(x).rows(), 1);
  Var centred = t.sub(x, t.rowwise_mean(x));
  Var sd = t.sqrt(t.add_scalar(t.rowwise_mean(t.square(centred)), Real(1e-4)));
  return t.mean(t.relu(t.add_scalar(t.scale(sd, Real(-1)), Real(1))));
}

MatF info_nce_self_exclusion(Eigen::Index K, Eigen::Index P) {
  MatF m = MatF::Zero(K, P);
  for (Eigen::Index j = 0; j < std::min(K, P); ++j) m(j, j) = kInfoNceExcluded;
  return m;
}

namespace {
IqlConfig value_only(IqlConfig c) {
  c.train_actor = false;
  return c;
}
}  // namespace

RcfdAlgorithm::RcfdAlgorithm(const RcfdConfig& cfg, uint64_t seed)
    : cfg_(cfg),
      seed_(seed),
      rng_(derive_seed(seed, SeedPurpose::kRcfdModel)),
      iql_(value_only(cfg.iql), derive_seed(seed, SeedPurpose::kAlgorithm)),
      vae_(cfg.iql.obs_dim, cfg.latent, cfg.encoder_hidden, cfg.decoder_hidden),
      actor_("policy", cfg.disentangle ? cfg.latent : cfg.iql.obs_dim, cfg.iql.act_dim, cfg.actor_hidden,
             static_cast<Real>(cfg.iql.max_action)),
      dynamics_("vae.dynamics", MlpConfig{cfg.latent + cfg.iql.act_dim, cfg.dynamics_hidden, cfg.iql.obs_dim + 1,
                                          Activation::kRelu, Activation::kNone, false, 1}),
      mask_("vae.mask",
            MlpConfig{cfg.latent, cfg.mask_hidden, 1, Activation::kElu, Activation::kNone, false, cfg.latent}),
      prior_("vae.prior", MlpConfig{cfg.latent + cfg.iql.act_dim, cfg.prior_hidden, 2 * cfg.latent, Activation::kRelu,
                                    Activation::kNone, false, 1}) {
  if (cfg.intervention_prob < 0 || cfg.intervention_prob > 1)
    throw std::invalid_argument("RCFD: intervention_prob must be in [0, 1]");
  if (cfg.temperature <= 0) throw std::invalid_argument("RCFD: temperature must be positive");
  if (cfg.hsic_samples < 2) throw std::invalid_argument("RCFD: hsic_samples must be at least 2");
  if (cfg.lambda_capacity < 0 || cfg.n_capacity < 0 || cfg.lambda_variance < 0)
    throw std::invalid_argument("RCFD: lambda_capacity, n_capacity and lambda_variance must be >= 0");
  if (cfg.lambda_mask < 0 || cfg.lambda_conditional_prior < 0)
    throw std::invalid_argument("RCFD: lambda_mask and lambda_conditional_prior must be >= 0");
  vae_.init(rng_);
  actor_.init(rng_);
  if (cfg.disentangle) vae_.collect(rep_params_);
  if (cfg.disentangle && cfg.lambda_dynamics > 0) {
    // its own stream: runs without the head initialise as before
    Rng dyn_rng(derive_seed(seed, SeedPurpose::kRcfdDynamics));
    dynamics_.init(dyn_rng);
    dynamics_.collect(rep_params_);
  }
  if (cfg.disentangle && cfg.lambda_mask > 0) {
    Rng mask_rng(derive_seed(seed, SeedPurpose::kRcfdMask));
    mask_.init(mask_rng);
    mask_.collect(rep_params_);
  }
  if (cfg.disentangle && cfg.lambda_conditional_prior > 0) {
    Rng prior_rng(derive_seed(seed, SeedPurpose::kRcfdPrior));
    prior_.init(prior_rng);
    prior_.collect(rep_params_);
  }
  actor_.collect(rep_params_);
  opt_ = Adam(rep_params_, AdamConfig{cfg.lr});
  c_.resize(cfg.disentangle ? cfg.latent : cfg.iql.obs_dim);
}

void RcfdAlgorithm::set_joint(std::shared_ptr<JointGcan> j) {
  joint_ = std::move(j);
  gcan_ = joint_ ? joint_->shared() : nullptr;
}

bool RcfdAlgorithm::repair_due(int64_t done) const {
  const int64_t first = cfg_.gcan_cfg.steps;
  return joint_ && done >= first && (done - first) % std::max<int64_t>(cfg_.joint_repair_every, 1) == 0;
}

void RcfdAlgorithm::set_steps(int64_t s) {
  iql_.set_steps(s);
  vae_.refresh();
  if (joint_) {
    joint_->touched();
    // the repair the uninterrupted run last made, with the GCAN as loaded (unless the next update makes one)
    if (s >= cfg_.gcan_cfg.steps && !repair_due(s)) joint_->repair(s);
  }
}

ParamList RcfdAlgorithm::actor_params() {
  ParamList p;
  vae_.collect(p);
  actor_.collect(p);
  return p;
}

ParamList RcfdAlgorithm::state_params() {
  ParamList p = iql_.params();  // critics, targets, value (and IQL's untrained actor)
  for (ParamF* q : actor_params()) p.push_back(q);
  if (cfg_.disentangle && cfg_.lambda_dynamics > 0) dynamics_.collect(p);
  if (cfg_.disentangle && cfg_.lambda_mask > 0) mask_.collect(p);
  if (cfg_.disentangle && cfg_.lambda_conditional_prior > 0) prior_.collect(p);
  if (joint_)
    for (ParamF* q : joint_->params()) p.push_back(q);
  return p;
}

std::vector<Adam*> RcfdAlgorithm::optimizers() {
  auto o = iql_.optimizers();
  o.push_back(&opt_);
  if (joint_) o.push_back(&joint_->optimizer());
  return o;
}

void RcfdAlgorithm::act(const Eigen::Ref<const VecF>& obs, Eigen::Ref<VecF> action) const {
  if (cfg_.disentangle) {
    vae_.causal_features(obs, c_);
    actor_.act(c_, action);
  } else {
    actor_.act(obs, action);
  }
}

std::map<std::string, double> RcfdAlgorithm::update(const Batch& b) {
  rng_.seed((seed_ ^ 0x510e527fade682d1ULL) + 0x9e3779b97f4a7c15ULL * static_cast<uint64_t>(iql_.steps() + 1));
  // the joint schedule: the log repaired by the current GCAN after gcan_cfg.steps steps, then
  // every joint_repair_every; the critics and the behaviour targets learn from the repaired log
  if (repair_due(iql_.steps())) joint_->repair(iql_.steps());
  const Batch* data = &b;
  if (joint_) {
    joint_->repaired_batch(b, joint_batch_);
    data = &joint_batch_;
  }
  const Batch& rb = *data;
  const int64_t step = iql_.steps();
  std::map<std::string, double> out;
  struct Ctx {
    RcfdAlgorithm* self;
    const Batch *b, *rb;
    int64_t step;
    std::map<std::string, double>* out;
  } ctx{this, &b, &rb, step, &out};
  // the representation step needs this step's advantage weights only: it runs beside the
  // critics' backward pass (on the second thread where there are two)
  const IqlLosses il = iql_.update(
      rb,
      [](void* p) {
        auto* c = static_cast<Ctx*>(p);
        c->self->representation_step(*c->b, *c->rb, c->step, *c->out);
      },
      &ctx);
  out["q"] = il.q;
  out["value"] = il.value;
  out["mean_adv"] = il.mean_adv;
  return out;
}

Var RcfdAlgorithm::mask_parents(TapeF& t, Var c) {
  // member i reads c o A_i (A_ji c_j: c masked by column i of A, self-loops off)
  if (!cfg_.disentangle || !(cfg_.lambda_mask > 0))
    throw std::logic_error("RCFD: the mask layer is off (lambda_mask 0 or disentangle false)");
  const int m = cfg_.latent;
  Var a = t.mul(t.param(vae_.adjacency()), t.constant(vae_.off_diagonal_mask()));
  std::vector<Var> cols, reps;
  cols.reserve(static_cast<size_t>(m));
  reps.reserve(static_cast<size_t>(m));
  for (int i = 0; i < m; ++i) {
    cols.push_back(t.slice_cols(a, i, 1));
    reps.push_back(c);
  }
  return mask_.forward(t, t.mul(t.concat_rows(reps), t.concat_rows(cols)));
}

void RcfdAlgorithm::representation_step(const Batch& b, const Batch& rb, int64_t step,
                                        std::map<std::string, double>& out) {
  const Eigen::Index B = b.size();
  const int m = cfg_.latent;
  TapeF& t = tape_;
  t.reset();
  // the encoder's input: in the joint schedule the logged states, repaired through the GCAN
  Var s = joint_ ? joint_->repaired_input(t, b) : t.constant(b.obs);
  Var w = cfg_.awr ? t.constant(iql_.advantage_weights()) : t.input(MatF::Ones(1, B));
  Var feat = s, total{};
  Var l_vae{}, l_cause{}, l_con{}, recon{}, kl{}, dag{}, l_ind{}, l_dyn{}, l_capacity{}, l_var{}, l_mask{}, l_prior{};
  double kl_n_value = 0;
  if (cfg_.disentangle) {
    const auto enc = vae_.encode(t, s);
    xi_eps_.resize(m, B);
    xi_n_.resize(m, B);
    rng_.fill_normal(xi_eps_);
    rng_.fill_normal(xi_n_);
    // a reparameterised draw mu + e^{lv / 2} xi
    auto draw = [&t](Var mu, Var lv, Var xi) { return t.add(mu, t.mul(t.exp(t.scale(lv, Real(0.5))), xi)); };
    Var eps = draw(enc.mu_eps, enc.logvar_eps, t.constant(xi_eps_));
    Var n = draw(enc.mu_n, enc.logvar_n, t.constant(xi_n_));
    Var c = vae_.scm(t, eps);
    // the decoder's causal input: c, or the mask layer's c^ = g(A o c) + eps
    Var c_dec = c;
    if (cfg_.lambda_mask > 0) {
      Var g = mask_parents(t, c);
      c_dec = t.add(g, eps);
      l_mask = t.mean(t.colwise_sum(t.square(t.sub(c, g))));
    }
    Var s_hat = vae_.decode(t, c_dec, n);
    recon = t.scale(t.mean(t.colwise_sum(t.square(t.sub(s_hat, s)))), Real(0.5));
    auto kl_of = [&](Var mu, Var lv) {
      // 0.5 sum(mu^2 + exp(lv) - lv - 1) per sample, averaged
      return t.scale(t.mean(t.colwise_sum(t.add_scalar(t.sub(t.add(t.square(mu), t.exp(lv)), lv), Real(-1)))),
                     Real(0.5));
    };
    Var kl_n = kl_of(enc.mu_n, enc.logvar_n);
    kl = t.add(kl_of(enc.mu_eps, enc.logvar_eps), kl_n);
    dag = vae_.dag_penalty(t);
    l_vae = t.add(t.add(recon, t.scale(kl, static_cast<Real>(cfg_.kl_weight))),
                  t.add(t.scale(dag, Real(3)), t.scale(t.square(dag), Real(0.5))));
    total = t.scale(l_vae, static_cast<Real>(cfg_.lambda_vae));
    if (l_mask.id >= 0) total = t.add(total, t.scale(l_mask, static_cast<Real>(cfg_.lambda_mask)));
    if (cfg_.lambda_conditional_prior > 0) {
      // the next state's negative ELBO under the conditional prior: its reconstruction, KL(q(n' | s')
      // || N(0, I)) and KL(q(eps' | s') || N(mu_p, e^lv_p)), the prior's moments from (phi(s), a);
      // what (phi(s), a) predicts of s' is cheap in eps', the rest costs its full KL in either
      const auto next = vae_.encode(t, t.constant(rb.next_obs));
      xi_next_.resize(2 * m, B);
      rng_.fill_normal(xi_next_);
      Var eps1 = draw(next.mu_eps, next.logvar_eps, t.input(xi_next_.topRows(m)));
      Var n1 = draw(next.mu_n, next.logvar_n, t.input(xi_next_.bottomRows(m)));
      Var c1 = vae_.scm(t, eps1);
      if (cfg_.lambda_mask > 0) c1 = t.add(mask_parents(t, c1), eps1);
      Var recon1 =
          t.scale(t.mean(t.colwise_sum(t.square(t.sub(vae_.decode(t, c1, n1), t.constant(rb.next_obs))))), Real(0.5));
      Var pp = prior_.forward(t, t.concat_rows({enc.phi, t.constant(rb.act)}));
      Var mu_p = t.slice_rows(pp, 0, m);
      Var lv_p = t.clamp(t.slice_rows(pp, m, m), Real(-10), Real(4));
      // 0.5 sum(lv_p - lv_q + (e^lv_q + (mu_q - mu_p)^2) / e^lv_p - 1) per sample, averaged
      Var ratio = t.div(t.add(t.exp(next.logvar_eps), t.square(t.sub(next.mu_eps, mu_p))), t.exp(lv_p));
      l_prior =
          t.scale(t.mean(t.colwise_sum(t.add_scalar(t.add(t.sub(lv_p, next.logvar_eps), ratio), Real(-1)))), Real(0.5));
      Var elbo1 =
          t.add(recon1, t.scale(t.add(l_prior, kl_of(next.mu_n, next.logvar_n)), static_cast<Real>(cfg_.kl_weight)));
      total = t.add(total, t.scale(elbo1, static_cast<Real>(cfg_.lambda_conditional_prior)));
    }
    if (cfg_.lambda_capacity > 0) {
      l_capacity = t.square(t.add_scalar(kl_n, static_cast<Real>(-cfg_.n_capacity)));
      total = t.add(total, t.scale(l_capacity, static_cast<Real>(cfg_.lambda_capacity)));
    }
    kl_n_value = t.scalar(kl_n);
    const int P = static_cast<int>(std::lround(cfg_.intervention_prob * static_cast<double>(B)));
    if (cfg_.perturbation && P >= 2) {
      // counterfactual states: the same causal features, perturbed non-causal ones
      xi_pert_.resize(m, P);
      rng_.fill_normal(xi_pert_, 0.0, cfg_.intervention_noise);
      Var n_t = t.add(t.slice_cols(n, 0, P), t.constant(xi_pert_));
      Var s_t = vae_.decode(t, t.slice_cols(c_dec, 0, P), n_t);
      Var phi_t = vae_.encode(t, s_t).phi;
      Var phi_s = t.slice_cols(enc.phi, 0, P);
      l_cause = cause_loss(t, phi_s, phi_t);
      // negatives: every state of the batch but the anchor itself
      if (self_mask_.rows() != B || self_mask_.cols() != P) self_mask_ = info_nce_self_exclusion(B, P);
      l_con = info_nce(t, phi_s, phi_t, enc.phi, self_mask_, cfg_.temperature);
      total = t.add(total, t.add(t.scale(l_cause, static_cast<Real>(cfg_.lambda_cause)),
                                 t.scale(l_con, static_cast<Real>(cfg_.lambda_contrastive))));
    }
    if (cfg_.lambda_independence > 0) {
      const int H = static_cast<int>(std::min<Eigen::Index>(cfg_.hsic_samples, B));
      if (hsic_centre_.rows() != H) hsic_centre_ = MatF::Identity(H, H) - MatF::Constant(H, H, Real(1) / H);
      l_ind = hsic(t, t.slice_cols(enc.phi, 0, H), t.slice_cols(enc.mu_n, 0, H), hsic_centre_);
      total = t.add(total, t.scale(l_ind, static_cast<Real>(cfg_.lambda_independence)));
    }
    if (cfg_.lambda_variance > 0) {
      l_var = t.add(variance_floor(t, enc.phi), variance_floor(t, enc.mu_n));
      total = t.add(total, t.scale(l_var, static_cast<Real>(cfg_.lambda_variance)));
    }
    if (cfg_.lambda_dynamics > 0) {
      // f(phi(s), a) predicts the (normalised) next state and the reward
      dyn_target_.resize(cfg_.iql.obs_dim + 1, B);
      dyn_target_.topRows(cfg_.iql.obs_dim) = rb.next_obs;
      dyn_target_.bottomRows(1) = rb.rew;
      Var pred = dynamics_.forward(t, t.concat_rows({enc.phi, t.constant(rb.act)}));
      l_dyn = t.mean(t.colwise_sum(t.square(t.sub(pred, t.constant(dyn_target_)))));
      total = t.add(total, t.scale(l_dyn, static_cast<Real>(cfg_.lambda_dynamics)));
    }
    feat = enc.phi;
  }
  Var bc = t.colwise_sum(t.square(t.sub(actor_.forward(t, feat), t.constant(rb.act))));
  Var l_bc = t.mean(t.mul(bc, w));
  total = cfg_.disentangle ? t.add(total, l_bc) : l_bc;
  Var l_cons{};
  if (joint_) {
    l_cons = joint_->consistency(t, rng_);
    total = t.add(total, t.scale(l_cons, static_cast<Real>(cfg_.gcan_cfg.lambda_consistency)));
  }
  t.backward(total);
  opt_.step(cosine_lr(cfg_.lr, step, cfg_.iql.actor_lr_steps));
  if (joint_) {
    // the GCAN's own step on the same gradient (its learning rate and clip, as when trained alone)
    clip_grad_norm(joint_->params(), kGcanGradClip);
    joint_->optimizer().step();
    joint_->touched();
  }
  if (cfg_.disentangle) vae_.refresh();
  out["actor"] = t.scalar(l_bc);
  out["total"] = t.scalar(total);
  if (cfg_.disentangle) {
    out["recon"] = t.scalar(recon);
    out["kl"] = t.scalar(kl);
    out["dag"] = t.scalar(dag);
    if (l_cause.id >= 0) {
      out["cause"] = t.scalar(l_cause);
      out["contrastive"] = t.scalar(l_con);
    }
    if (l_ind.id >= 0) out["independence"] = t.scalar(l_ind);
    if (l_dyn.id >= 0) out["dynamics"] = t.scalar(l_dyn);
    out["kl_n"] = kl_n_value;
    if (l_capacity.id >= 0) out["capacity"] = t.scalar(l_capacity);
    if (l_var.id >= 0) out["variance"] = t.scalar(l_var);
    if (l_mask.id >= 0) out["mask"] = t.scalar(l_mask);
    if (l_prior.id >= 0) out["conditional_prior"] = t.scalar(l_prior);
  }
  if (joint_) out["consistency"] = t.scalar(l_cons);
}

Bundle RcfdAlgorithm::make_bundle(const PolicyMeta& meta, const std::map<std::string, std::string>& extra) {
  if (joint_) joint_->ensure_calibrated(iql_.steps());
  return make_rcfd_bundle(meta, *this, gcan_.get(), extra);
}

}  // namespace rcfd
