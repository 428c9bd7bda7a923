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

TEST(Sac, CriticAndTemperatureLearningRatesAreTheirOwn) {
  SacConfig cfg;
  cfg.obs_dim = 1;
  cfg.act_dim = 1;
  cfg.hidden = {16};
  auto after = [&](double critic_lr, double alpha_lr) {
    SacConfig c = cfg;
    c.critic_lr = critic_lr;
    c.alpha_lr = alpha_lr;
    Sac sac(c, 0);
    Rng rng(1);
    for (int i = 0; i < 20; ++i) sac.update(rcfd_test::bandit_batch(rng, 32));
    std::vector<float> flat;
    for (const ParamF* p : sac.params()) flat.insert(flat.end(), p->value.data(), p->value.data() + p->value.size());
    return std::make_pair(flat, sac.alpha());
  };
  // unset (0) means the actor's rate, bit for bit
  const auto unset = after(0, 0), same = after(cfg.lr, cfg.lr);
  EXPECT_EQ(unset.first, same.first);
  EXPECT_EQ(unset.second, same.second);
  // a faster temperature moves alpha further from 1 in the same number of updates
  const auto fast_alpha = after(0, 10 * cfg.lr);
  EXPECT_GT(std::abs(fast_alpha.second - 1.0), 5 * std::abs(unset.second - 1.0));
  // a different critic rate changes the parameters
  EXPECT_NE(after(10 * cfg.lr, 0).first, unset.first);
}
