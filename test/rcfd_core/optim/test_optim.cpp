// Optimisers against hand-computed steps, a regression with known coefficients, clipping,
// schedules and target updates.
#include <gtest/gtest.h>
#include <rcfd_core/optim/optim.h>

#include <cmath>

using namespace rcfd;

TEST(Adam, ConstantGradientMovesByLrPerStep) {
  // with a constant gradient the bias-corrected ratio m/sqrt(v) is exactly 1: p -= lr each step
  ParamF p("p", 1, 1);
  p.value(0, 0) = 1.0f;
  Adam opt({&p}, AdamConfig{0.1});
  for (int i = 0; i < 3; ++i) {
    p.grad(0, 0) = 0.5f;
    opt.step();
  }
  EXPECT_NEAR(p.value(0, 0), 0.7f, 1e-5f);  // float32 arithmetic
}

TEST(Adam, HandComputedTwoSteps) {
  // g1 = 1, g2 = -2, lr = 0.01, betas (0.9, 0.999), eps 1e-8
  ParamF p("p", 1, 1);
  p.value(0, 0) = 0.0f;
  Adam opt({&p}, AdamConfig{0.01});
  p.grad(0, 0) = 1.0f;
  opt.step();
  // m = 0.1, v = 0.001 -> mhat = 1, vhat = 1 -> p = -0.01
  EXPECT_NEAR(p.value(0, 0), -0.01f, 1e-7f);
  p.grad(0, 0) = -2.0f;
  opt.step();
  // m = 0.09 - 0.2 = -0.11, v = 0.000999 + 0.004 = 0.004999; mhat = -0.11/0.19, vhat = 0.004999/0.001999
  const double mhat = -0.11 / 0.19, vhat = 0.004999 / (1 - 0.999 * 0.999);
  EXPECT_NEAR(p.value(0, 0), -0.01 - 0.01 * mhat / (std::sqrt(vhat) + 1e-8), 1e-6);
}

TEST(Adam, DecoupledWeightDecay) {
  ParamF p("p", 1, 1);
  p.value(0, 0) = 1.0f;
  Adam opt({&p}, AdamConfig{0.1, 0.9, 0.999, 1e-8, 0.1, true});
  for (int i = 0; i < 2; ++i) {
    p.grad(0, 0) = 0.5f;
    opt.step();
  }
  // p <- p (1 - lr wd) - lr: 1 * 0.99 - 0.1 = 0.89; 0.89 * 0.99 - 0.1 = 0.7811
  EXPECT_NEAR(p.value(0, 0), 0.7811f, 1e-5f);
}

TEST(Adam, RegressionRecoversKnownCoefficients) {
  // y = 3 x1 - 2 x2 + 0.5
  Rng rng(1);
  Linear l("l", 2, 1);
  l.init(rng);
  ParamList params;
  l.collect(params);
  Adam opt(params, AdamConfig{0.05});
  MatF x(2, 128), y(1, 128);
  rng.fill_uniform(x, -1, 1);
  y = 3 * x.row(0) - 2 * x.row(1);
  y.array() += 0.5f;
  TapeF t;
  for (int i = 0; i < 1500; ++i) {
    t.reset();
    Var loss = t.mse(l.forward(t, t.constant(x)), t.constant(y));
    t.backward(loss);
    opt.step(cosine_lr(0.05, i, 1500, 1e-4));
  }
  EXPECT_NEAR(l.weight.value(0, 0), 3.0f, 1e-3f);
  EXPECT_NEAR(l.weight.value(0, 1), -2.0f, 1e-3f);
  EXPECT_NEAR(l.bias.value(0, 0), 0.5f, 1e-3f);
}

// the two-thread form (begin_step, then every part, in any order) is the same update, bit for bit
TEST(Adam, UpdateInPartsEqualsOneStep) {
  for (const AdamConfig cfg : {AdamConfig{1e-3}, AdamConfig{1e-3, 0.9, 0.999, 1e-8, 0.01, false},
                               AdamConfig{1e-3, 0.9, 0.999, 1e-8, 0.01, true}}) {
    Rng rng(3);
    ParamF a("a", 37, 5), b("b", 1, 1), ta("ta", 37, 5), tb("tb", 1, 1);
    rng.fill_uniform(a.value, -1, 1);
    rng.fill_uniform(ta.value, -1, 1);
    ParamF a2 = a, b2 = b, ta2 = ta, tb2 = tb;
    Adam whole({&a, &b}, cfg), parts({&a2, &b2}, cfg);
    for (int t = 0; t < 5; ++t) {
      rng.fill_normal(a.grad);
      rng.fill_normal(b.grad);
      a2.grad = a.grad;
      b2.grad = b.grad;
      whole.step(t % 2 ? 1e-3 : 2e-3);
      parts.begin_step(t % 2 ? 1e-3 : 2e-3);
      for (int k : {2, 0, 1}) parts.update(k, 3);
      polyak_update({&ta, &tb}, {&a, &b}, 0.05);
      for (int k : {1, 0, 2}) polyak_update({&ta2, &tb2}, {&a2, &b2}, 0.05, k, 3);
    }
    EXPECT_EQ(a.value, a2.value);
    EXPECT_EQ(b.value, b2.value);
    EXPECT_EQ(ta.value, ta2.value);
    EXPECT_EQ(tb.value, tb2.value);
    EXPECT_EQ(parts.steps(), 5);
    EXPECT_NE(a.value, ta.value);
  }
}

TEST(ClipGradNorm, ScalesToMaxNorm) {
  ParamF a("a", 1, 1), b("b", 1, 1);
  a.grad(0, 0) = 3;
  b.grad(0, 0) = 4;
  EXPECT_NEAR(clip_grad_norm({&a, &b}, 1.0), 5.0, 1e-9);
  EXPECT_NEAR(a.grad(0, 0), 0.6f, 1e-6f);
  EXPECT_NEAR(b.grad(0, 0), 0.8f, 1e-6f);
  clip_grad_norm({&a, &b}, 10.0);  // below the limit: unchanged
  EXPECT_NEAR(a.grad(0, 0), 0.6f, 1e-6f);
}

TEST(Schedules, CosineAndPolyak) {
  EXPECT_DOUBLE_EQ(cosine_lr(1.0, 0, 100), 1.0);
  EXPECT_NEAR(cosine_lr(1.0, 50, 100), 0.5, 1e-12);
  EXPECT_NEAR(cosine_lr(1.0, 100, 100, 0.1), 0.1, 1e-12);
  ParamF tgt("w", 2, 2), src("w", 2, 2);
  src.value.setOnes();
  polyak_update({&tgt}, {&src}, 0.005);
  EXPECT_TRUE((tgt.value.array() == 0.005f).all());
  ParamF wrong("w", 3, 2);
  EXPECT_THROW(polyak_update({&wrong}, {&src}, 0.5), std::invalid_argument);
}
