// rcfd_core: IQL update step.
#include "rcfd_core/algorithms/iql.h"

#include <atomic>
#include <exception>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

#include "rcfd_core/autodiff/gemm.h"

namespace rcfd {

namespace {
inline void spin_pause() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#endif
}

// runs a() and b(), concurrently on two OpenMP threads when parallel (an if(false) OpenMP region
// would still allocate a team in libgomp, so the serial case bypasses OpenMP)
template <typename A, typename B>
void run_pair(bool parallel, A&& a, B&& b) {
  if (!parallel) {
    a();
    b();
    return;
  }
  // an exception must not leave an OpenMP region: each is kept and rethrown after it
  std::exception_ptr ea, eb;
#pragma omp parallel sections num_threads(2)
  {
#pragma omp section
    try {
      a();
    } catch (...) {
      ea = std::current_exception();
    }
#pragma omp section
    try {
      b();
    } catch (...) {
      eb = std::current_exception();
    }
  }
  if (ea) std::rethrow_exception(ea);
  if (eb) std::rethrow_exception(eb);
}
}  // namespace

Iql::Iql(const IqlConfig& cfg, uint64_t seed)
    : cfg_(cfg),
      rng_(seed),
      q_("q", MlpConfig{cfg.obs_dim + cfg.act_dim, cfg.hidden, 1, Activation::kRelu, Activation::kNone, false,
                        cfg.num_critics}),
      q_target_("q_target", q_.config()),
      v_("v", MlpConfig{cfg.obs_dim, cfg.hidden, 1, Activation::kRelu, Activation::kNone, false, 1}),
      actor_("actor", cfg.obs_dim, cfg.act_dim, cfg.hidden, cfg.max_action) {
  if (cfg.obs_dim <= 0 || cfg.act_dim <= 0) throw std::invalid_argument("IQL: obs_dim and act_dim must be positive");
  if (cfg.edac_init)
    q_.init(rng_, LinearInit::uniform(3e-3), /*constant_hidden_bias=*/true, 0.1);
  else
    q_.init(rng_);
  v_.init(rng_);
  actor_.init(rng_);
  q_.collect(q_params_);
  q_target_.collect(q_target_params_);
  v_.collect(v_params_);
  actor_.collect(actor_params_);
  hard_update(q_target_params_, q_params_);
  const AdamConfig adam{cfg.lr};
  q_opt_ = Adam(q_params_, adam);
  v_opt_ = Adam(v_params_, adam);
  actor_opt_ = Adam(actor_params_, adam);
}

ParamList Iql::params() {
  ParamList all;
  for (const ParamList* l : {&q_params_, &q_target_params_, &v_params_, &actor_params_})
    all.insert(all.end(), l->begin(), l->end());
  return all;
}

MatF Iql::q_values(const MatF& obs, const MatF& act) {
  if (obs.rows() != cfg_.obs_dim || act.rows() != cfg_.act_dim || obs.cols() != act.cols())
    shape_error("IQL q_values obs/act", shape_str(cfg_.obs_dim + cfg_.act_dim, obs.cols()), obs.rows() + act.rows(),
                act.cols());
  TapeF t;
  return t.value(t.quantile(q_.forward(t, t.concat_rows({t.constant(obs), t.constant(act)}), /*frozen=*/true),
                            static_cast<Real>(cfg_.quantile)));
}

MatF Iql::values(const MatF& obs) {
  if (obs.rows() != cfg_.obs_dim)
    shape_error("IQL values obs", std::to_string(cfg_.obs_dim) + " rows", obs.rows(), obs.cols());
  TapeF t;
  return t.value(v_.forward(t, t.constant(obs), /*frozen=*/true));
}

void Iql::check_batch(const Batch& b) const {
  const Eigen::Index B = b.size();
  if (b.obs.rows() != cfg_.obs_dim)
    shape_error("IQL batch obs", std::to_string(cfg_.obs_dim) + " rows", b.obs.rows(), B);
  if (b.act.rows() != cfg_.act_dim || b.act.cols() != B)
    shape_error("IQL batch act", shape_str(cfg_.act_dim, B), b.act.rows(), b.act.cols());
  if (b.next_obs.rows() != cfg_.obs_dim || b.next_obs.cols() != B)
    shape_error("IQL batch next_obs", shape_str(cfg_.obs_dim, B), b.next_obs.rows(), b.next_obs.cols());
  if (b.rew.size() != B || b.done.size() != B)
    shape_error("IQL batch rew/done", shape_str(1, B), b.rew.rows(), b.rew.cols());
}

IqlLosses Iql::update(const Batch& b, void (*beside)(void*), void* ctx) {
  check_batch(b);
  const Eigen::Index B = b.size();
  sa_.resize(cfg_.obs_dim + cfg_.act_dim, B);
  sa_.topRows(cfg_.obs_dim) = b.obs;
  sa_.bottomRows(cfg_.act_dim) = b.act;
  TapeF &tq = tape_q_, &tv = tape_va_, &tt = tape_t_;
  tq.reset();
  tv.reset();
  const bool parallel = Eigen::nbThreads() > 1;
  // bf16 products keep per-thread packing buffers: set them up on both threads once, so that no
  // step allocates whichever thread runs which half
  if (parallel && !gemm_threads_ready_ && effective_matmul_precision() == MatmulPrecision::kBf16) {
    prepare_gemm_threads(2);
    gemm_threads_ready_ = true;
  }
  Var v_pred, loss_q, loss_v, loss_pi;
  IqlLosses out;
  // td target y = r + gamma (1 - done) V(s'), V before this step's update
  auto td_target = [&] {
    next_v_ = tv.value(v_.forward(tv, tv.constant(b.next_obs), /*frozen=*/true));
    y_.resize(1, B);
    y_.array() = b.rew.array() + static_cast<Real>(cfg_.gamma) * (Real(1) - b.done.array()) * next_v_.array();
    if (cfg_.clip_target) y_ = y_.cwiseMax(Real(-100)).cwiseMin(Real(1000));
  };
  // phase 1 (no gradient): min_i Q_target_i(s, a) | V(s') and V(s)
  auto phase1 = [&] {
    run_pair(
        parallel,
        [&] {
          q_min_ = tq.value(
              tq.quantile(q_target_.forward(tq, tq.constant(sa_), /*frozen=*/true), static_cast<Real>(cfg_.quantile)));
        },
        [&] {
          td_target();
          v_pred = v_.forward(tv, tv.constant(b.obs));
        });
  };
  if (beside && !cfg_.train_actor) {
    // a beside job and no actor (RCFD's value learning). phase 1 (no gradient): min_i
    // Q_target_i(s, a) | V(s') and V(s); then the advantage weights, and the critics and the value
    // step on one thread, the job on the other
    phase1();
    advantage_weights_from(tv.value(v_pred));
    run_pair(
        parallel,
        [&] {
          loss_q = critic_backward();
          out.mean_adv = value_actor_step(b, v_pred, loss_v, loss_pi, /*weights_done=*/true);
        },
        [&] { beside(ctx); });
  } else if (cfg_.num_critics <= 2) {
    // phase 1 (no gradient): min_i Q_target_i(s, a) | V(s') and V(s); phase 2: the critics |
    // the value and actor step (and the job)
    phase1();
    run_pair(
        parallel, [&] { loss_q = critic_backward(); },
        [&] {
          out.mean_adv = value_actor_step(b, v_pred, loss_v, loss_pi, /*weights_done=*/false);
          if (beside) beside(ctx);
        });
  } else {
    // an ensemble (RIQL's five critics): the critic passes are most of the step, so they start
    // as soon as y is there. They need y only, the value step min_i Q_target_i(s, a): the value
    // thread computes y first and hands it over, then the target critics, the value and actor
    // step and the job; the critic thread waits for y, then runs its passes. RIQL's two-thread step
    // is about a quarter faster so; with two critics the layout was slower than the phases above
    // in two alternating pairs of runs (IQL 3.85 -> 4.74 and 3.07 -> 3.72 ms on two threads;
    // docs/results/engine-speed.md). The producer is the first section, so a team of one thread
    // runs it first.
    tt.reset();
    std::atomic<int> y_state{0};  // 0: pending, 1: ready, 2: the producer failed before it
    run_pair(
        parallel,
        [&] {
          try {
            td_target();
          } catch (...) {
            y_state.store(2, std::memory_order_release);
            throw;
          }
          y_state.store(1, std::memory_order_release);
          q_min_ = tt.value(
              tt.quantile(q_target_.forward(tt, tt.constant(sa_), /*frozen=*/true), static_cast<Real>(cfg_.quantile)));
          v_pred = v_.forward(tv, tv.constant(b.obs));
          out.mean_adv = value_actor_step(b, v_pred, loss_v, loss_pi, /*weights_done=*/false);
          if (beside) beside(ctx);
        },
        [&] {
          int st;
          while ((st = y_state.load(std::memory_order_acquire)) == 0) spin_pause();
          if (st == 1) loss_q = critic_backward();
        });
  }
  // phase 3: the critics' Adam step and Polyak update, half of every parameter on each thread
  // (the critic half above does two networks' passes, the other half one and a half)
  q_opt_.begin_step();
  run_pair(
      parallel,
      [&] {
        q_opt_.update(0, 2);
        polyak_update(q_target_params_, q_params_, cfg_.tau, 0, 2);
      },
      [&] {
        q_opt_.update(1, 2);
        polyak_update(q_target_params_, q_params_, cfg_.tau, 1, 2);
      });
  ++steps_;
  out.value = tv.scalar(loss_v);
  out.q = tq.scalar(loss_q);
  out.actor = cfg_.train_actor ? tv.scalar(loss_pi) : 0.0;
  return out;
}

Var Iql::critic_backward() {
  TapeF& tq = tape_q_;
  // L_Q = mean over members and batch of (Q_i(s, a) - y)^2
  Var td = tq.sub(q_.forward(tq, tq.constant(sa_)), tq.constant(y_));
  Var loss_q = cfg_.huber_sigma > 0
                   ? tq.mean(tq.smooth_l1(td, static_cast<Real>(1.0 / (cfg_.huber_sigma * cfg_.huber_sigma))))
                   : tq.mean(tq.square(td));
  tq.backward(loss_q);
  return loss_q;
}

void Iql::advantage_weights_from(const MatF& v_pred) {
  adv_weight_.resize(1, v_pred.cols());
  adv_weight_.array() =
      (static_cast<Real>(cfg_.beta) * (q_min_ - v_pred).array()).exp().min(static_cast<Real>(cfg_.max_weight));
}

double Iql::value_actor_step(const Batch& b, Var v_pred, Var& loss_v, Var& loss_pi, bool weights_done) {
  TapeF& tv = tape_va_;
  const Eigen::Index B = b.size();
  // L_V = mean(|tau - 1[adv < 0]| adv^2), adv = min Q_target - V(s)
  Var adv = tv.sub(tv.constant(q_min_), v_pred);
  const auto& adv_val = tv.value(adv);
  const auto tau = static_cast<Real>(cfg_.expectile);
  v_weight_.resize(1, B);
  v_weight_.array() = tau + (Real(1) - 2 * tau) * (adv_val.array() < 0).cast<Real>();
  loss_v = tv.mean(tv.mul(tv.square(adv), tv.constant(v_weight_)));
  // L_pi = mean(min(exp(beta adv), max_weight) ||pi(s) - a||^2), adv from before the V step
  if (!weights_done) advantage_weights_from(tv.value(v_pred));
  if (!cfg_.train_actor) {
    loss_pi = loss_v;
    tv.backward(loss_v);
    v_opt_.step();
  } else {
    Var bc = tv.colwise_sum(tv.square(tv.sub(actor_.forward(tv, tv.constant(b.obs)), tv.constant(b.act))));
    loss_pi = tv.mean(tv.mul(bc, tv.constant(adv_weight_)));
    // value and actor share no parameters: one backward pass serves both
    tv.backward(tv.add(loss_v, loss_pi));
    v_opt_.step();
    actor_opt_.step(cosine_lr(cfg_.lr, steps_, cfg_.actor_lr_steps));
  }
  return static_cast<double>(adv_val.mean());
}

std::map<std::string, double> IqlAlgorithm::update(const Batch& b) {
  const IqlLosses l = iql_.update(b);
  return {{"value", l.value}, {"q", l.q}, {"actor", l.actor}, {"mean_adv", l.mean_adv}};
}

ParamList IqlAlgorithm::actor_params() {
  ParamList p;
  iql_.actor().collect(p);
  return p;
}

}  // namespace rcfd
