// RCFD's joint schedule (joint.h): the GCAN trained inside J. Its differentiable repair of a
// batch must be the offline repair's, every term of J must reach the GCAN, and l_consistency
// must change the training (it cannot in the staged schedule, where Adam cancels it).
#include <gtest/gtest.h>
#include <rcfd_core/autodiff/seed.h>
#include <rcfd_core/pipeline/train.h>
#include <rcfd_core/rcfd/joint.h>
#include <rcfd_core/rcfd/rcfd.h>

#include <memory>

#include "gcan_fixtures.h"

using namespace rcfd;
using rcfd_test::corrupted_obs;

namespace {

GcanConfig joint_gcan() {
  GcanConfig g;
  g.embed = 16;
  g.hidden = 32;
  g.batch = 64;
  g.lr = 2e-3;
  g.steps = 300;  // the first repair
  g.trim = 0.3;
  return g;
}

RcfdConfig joint_config(const Dataset& d, double lambda_consistency) {
  RcfdConfig c;
  c.iql.obs_dim = d.obs_dim();
  c.iql.act_dim = d.act_dim();
  c.iql.hidden = {32, 32};
  c.iql.actor_lr_steps = 1000;
  c.latent = 3;
  c.encoder_hidden = {32};
  c.decoder_hidden = {32};
  c.actor_hidden = {32};
  c.joint = true;
  c.joint_repair_every = 100000;
  c.gcan_cfg = joint_gcan();
  c.gcan_cfg.lambda_consistency = lambda_consistency;
  return c;
}

struct Normalised {
  VecF mean, sd;
  MatF obs, next;
};

Normalised normalise(const Dataset& d) {
  Normalised n;
  obs_stats(d, n.mean, n.sd);
  n.obs = (d.obs.colwise() - n.mean).array().colwise() / n.sd.array();
  n.next = (d.next_obs.colwise() - n.mean).array().colwise() / n.sd.array();
  return n;
}

std::shared_ptr<const Dataset> borrowed(const Dataset& d) {
  return std::shared_ptr<const Dataset>(&d, [](const Dataset*) {});
}

// an RCFD algorithm in the joint schedule on the linear system's corrupted log, and its batches
struct JointRun {
  JointRun(const Dataset& d, double lambda_consistency, uint64_t seed)
      : JointRun(d, joint_config(d, lambda_consistency), seed) {}
  JointRun(const Dataset& d, const RcfdConfig& cfg, uint64_t seed)
      : data(d), norm(normalise(d)), algo(cfg, seed), rng(seed + 1) {
    joint =
        std::make_shared<JointGcan>(borrowed(d), algo.config().gcan_cfg, seed, norm.mean, norm.sd, nullptr, false, "");
    algo.set_joint(joint);
    b.resize(d.obs_dim(), d.act_dim(), 128);
  }
  void steps(int k) {
    for (int i = 0; i < k; ++i) {
      sample_batch(norm.obs, norm.next, data, rng, b);
      algo.update(b);
    }
  }
  MatF gcan_values() {
    MatF all;
    for (ParamF* p : joint->params()) {
      MatF v = Eigen::Map<const MatF>(p->value.data(), p->value.size(), 1);
      MatF next(all.rows() + v.rows(), 1);
      next << all, v;
      all = next;
    }
    return all;
  }
  const Dataset& data;
  Normalised norm;
  RcfdAlgorithm algo;
  std::shared_ptr<JointGcan> joint;
  Rng rng;
  Batch b;
};

}  // namespace

TEST(JointObjective, TheDifferentiableRepairIsTheOfflineRepair) {
  // after the first repair, the encoder's input for a flagged state is what the offline repair
  // wrote for it (the same GCAN, hidden channels and repair weights), in the batch's normalisation
  const auto& c = corrupted_obs();
  JointRun run(c.data, 0.7, 11);
  const int first = static_cast<int>(run.joint->gcan().config().steps);
  run.steps(first);
  ASSERT_FALSE(run.joint->has_repair());
  run.joint->repair(first);  // as the next update would, before its step
  sample_batch(run.norm.obs, run.norm.next, run.data, run.rng, run.b);
  ASSERT_GT(run.joint->flagged_states(), c.data.size() / 10) << "the repair flagged almost nothing";
  // a batch of transitions, compared with the repaired copy
  Batch rep;
  run.joint->repaired_batch(run.b, rep);
  TapeF t;
  Var s = run.joint->repaired_input(t, run.b);
  const MatF& v = t.value(s);
  int flagged = 0, same = 0;
  for (Eigen::Index k = 0; k < run.b.size(); ++k) {
    if ((rep.obs.col(k) - run.b.obs.col(k)).cwiseAbs().maxCoeff() == 0.0f) {
      EXPECT_EQ((v.col(k) - run.b.obs.col(k)).cwiseAbs().maxCoeff(), 0.0f) << "an unflagged state must pass as logged";
      continue;
    }
    ++flagged;
    // the offline repair judges a flagged state a second time against the repaired past and may
    // keep that repair (diagnose_in_better_past); the logged past's repair is the rule here
    same += (v.col(k) - rep.obs.col(k)).cwiseAbs().maxCoeff() < 1e-3f;
  }
  ASSERT_GT(flagged, 10);
  EXPECT_GT(same, flagged * 6 / 10) << same << " of " << flagged << " flagged states repaired as the offline repair";
}

TEST(JointObjective, EveryTermOfJReachesTheGcan) {
  // with l_consistency = 0 the GCAN learns nothing before the first repair (no term of J depends
  // on it) and then learns from L_BC, L_cause, L_contrastive and L_VAE through its repair of the
  // encoder's input
  const auto& c = corrupted_obs();
  JointRun run(c.data, 0.0, 12);
  const MatF start = run.gcan_values();
  run.steps(static_cast<int>(run.joint->gcan().config().steps));
  EXPECT_EQ((run.gcan_values() - start).cwiseAbs().maxCoeff(), 0.0f);
  run.steps(50);
  ASSERT_TRUE(run.joint->has_repair());
  EXPECT_GT((run.gcan_values() - start).cwiseAbs().maxCoeff(), 1e-4f);
  // joint_input_gradient off: the repair still feeds the encoder, but nothing of J but
  // L_consistency (here weighted 0) moves the GCAN
  JointRun stopped(c.data, 0.0, 12);
  stopped.joint->input_gradient = false;
  const MatF start2 = stopped.gcan_values();
  stopped.steps(static_cast<int>(stopped.joint->gcan().config().steps) + 50);
  ASSERT_TRUE(stopped.joint->has_repair());
  EXPECT_GT(stopped.joint->flagged_states(), 0u);
  EXPECT_EQ((stopped.gcan_values() - start2).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(JointObjective, LambdaConsistencyChangesTheGcansStep) {
  // Adam's first step is lr g / |g| per parameter: invariant to the scale of the gradient. In the
  // staged schedule L_consistency is the GCAN's only loss, so its first step is the same for any
  // l_consistency (and its later steps nearly so: only the gradient clip, where it acts on one
  // weight and not on the other, breaks the invariance)
  const auto& c = corrupted_obs();
  GcanConfig g = joint_gcan();
  g.steps = 1;
  g.lambda_consistency = 0.5;
  Gcan a = train_gcan(c.data, g, 3);
  g.lambda_consistency = 1.0;
  Gcan b = train_gcan(c.data, g, 3);
  const ParamList pa = a.params(), pb = b.params();
  Eigen::Index staged_moved = 0, total = 0;
  for (size_t k = 0; k < pa.size(); ++k) {
    // a sign turned moves a parameter by 2 lr = 4e-3; Adam's epsilon leaves much less
    staged_moved += ((pa[k]->value - pb[k]->value).array().abs() > 1e-3f).count();
    total += pa[k]->value.size();
  }
  EXPECT_EQ(staged_moved, 0) << staged_moved << " of " << total << " staged GCAN parameters moved with l_consistency";
  // in the joint schedule the GCAN's gradient is l_consistency dL_consistency plus the gradient
  // of the rest of J through its repair: the weight turns it, and the first step differs
  auto first_step = [&](double lambda) {
    RcfdConfig cfg = joint_config(c.data, lambda);
    cfg.gcan_cfg.steps = 0;  // repair before the first update (an untrained GCAN flags plenty)
    JointRun run(c.data, cfg, 13);
    const MatF start = run.gcan_values();
    run.steps(1);
    return MatF(run.gcan_values() - start);
  };
  const MatF half = first_step(0.5), one = first_step(1.0);
  EXPECT_GT(half.cwiseAbs().maxCoeff(), 1e-4f);
  const Eigen::Index turned = ((half - one).array().abs() > 1e-3f).count();
  std::printf("joint: %ld of %ld GCAN parameters took another step\n", static_cast<long>(turned),
              static_cast<long>(half.size()));
  EXPECT_GT(turned, half.size() / 100) << turned << " of " << half.size() << " GCAN parameters moved differently";
}
