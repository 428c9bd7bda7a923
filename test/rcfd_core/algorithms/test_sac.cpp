// SAC: learning on a bandit with a known optimum.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/sac.h>

#include "bandit.h"

using namespace rcfd;

TEST(Sac, LearnsTheBestActionOfABandit) {
  // one-step episodes: r = -(a - 0.5 s)^2, so the best deterministic action is 0.5 s
  SacConfig cfg;
  cfg.obs_dim = 1;
  cfg.act_dim = 1;
  cfg.hidden = {64, 64};
  cfg.lr = 1e-3;
  Sac sac(cfg, 0);
  Rng rng(1);
  for (int i = 0; i < 2500; ++i) sac.update(rcfd_test::bandit_batch(rng, 128));
  EXPECT_LT(rcfd_test::bandit_error([&](const VecF& s, VecF& a) { sac.act(s, a); }, -0.9f, 0.9f, 21), 0.1);
  EXPECT_LT(sac.alpha(), 1.0);  // the temperature moved towards the target entropy
}
