// Corruption: selection rate, perturbation bounds, reward replacement, records that match the
// changes exactly, reproducibility, and adversarial perturbations that stay in the box and lower
// the attacker's Q.
#include <gtest/gtest.h>
#include <rcfd_core/algorithms/edac.h>
#include <rcfd_core/data/corrupt.h>

#include <cmath>

using namespace rcfd;

namespace {
Dataset synthetic(int n, uint64_t seed) {
  Dataset d;
  d.info.env = "hopper";
  Rng rng(seed);
  for (int i = 0; i < n; ++i) {
    VecF o(4), a(2), o2(4);
    rng.fill_normal(o, 0, 2);
    rng.fill_uniform(a, -1, 1);
    rng.fill_normal(o2, 0, 2);
    d.push(o, a, static_cast<float>(rng.normal()), o2, false, false, static_cast<uint32_t>(i / 50),
           static_cast<uint32_t>(i % 50));
  }
  d.shrink();
  return d;
}

VecF pop_std(const MatF& x) {
  const Eigen::VectorXd m = x.cast<double>().rowwise().mean();
  return ((x.cast<double>().colwise() - m).array().square().rowwise().mean().sqrt()).cast<float>().matrix();
}

const MatF& field_of(const Dataset& d, const std::string& f) {
  return f == "observation" ? d.obs : f == "action" ? d.act : f == "reward" ? d.rew : d.next_obs;
}
}  // namespace

TEST(Corrupt, RandomProtocol) {
  const int n = 20000;
  const Dataset clean = synthetic(n, 1);
  CorruptionOptions o;
  o.elements = parse_elements("obs,act,rew,dyn");
  o.rate = 0.3;
  o.scale = 0.5;
  o.seed = 7;
  const CorruptionResult r = corrupt_dataset(clean, o);
  const double sigma = std::sqrt(n * 0.3 * 0.7);
  ASSERT_EQ(r.summary.size(), 4u);
  for (const auto& s : r.summary) {
    EXPECT_NEAR(static_cast<double>(s.corrupted), 0.3 * n, 4 * sigma) << s.element;  // binomial, 4 sigma
    if (s.element != "rew") {
      EXPECT_NEAR(s.mean_abs_delta_std, 0.25, 0.01) << s.element;  // E|U[-eps,eps]| = eps/2
    }
  }
  const VecF sd_obs = pop_std(clean.obs), sd_act = pop_std(clean.act), sd_next = pop_std(clean.next_obs);
  // every record matches the data, and every change has a record
  MatF touched_obs = MatF::Zero(4, n), touched_act = MatF::Zero(2, n), touched_rew = MatF::Zero(1, n),
       touched_next = MatF::Zero(4, n);
  for (const auto& rec : r.records) {
    const MatF& before = field_of(clean, rec.field);
    const MatF& after = field_of(r.data, rec.field);
    MatF& touched = rec.field == "observation" ? touched_obs
                    : rec.field == "action"    ? touched_act
                    : rec.field == "reward"    ? touched_rew
                                               : touched_next;
    EXPECT_EQ(rec.mode, "random");
    for (size_t k = 0; k < rec.dims.size(); ++k) {
      const auto j = static_cast<Eigen::Index>(rec.dims[k]);
      ASSERT_EQ(rec.clean[k], before(j, rec.index));
      ASSERT_EQ(rec.corrupted[k], after(j, rec.index));
      touched(j, rec.index) = 1;
      if (rec.field == "reward") {
        EXPECT_LE(std::abs(rec.corrupted[k]), 30 * 0.5f);  // replaced by U[-30 eps, 30 eps]
      } else {
        const VecF& sd = rec.field == "observation" ? sd_obs : rec.field == "action" ? sd_act : sd_next;
        EXPECT_LE(std::abs(rec.corrupted[k] - rec.clean[k]), 0.5f * sd(j) * (1 + 1e-5f) + 1e-6f);
      }
    }
  }
  EXPECT_TRUE(((r.data.obs.array() != clean.obs.array()) <= (touched_obs.array() > 0)).all());
  EXPECT_TRUE(((r.data.act.array() != clean.act.array()) <= (touched_act.array() > 0)).all());
  EXPECT_TRUE(((r.data.rew.array() != clean.rew.array()) <= (touched_rew.array() > 0)).all());
  EXPECT_TRUE(((r.data.next_obs.array() != clean.next_obs.array()) <= (touched_next.array() > 0)).all());
  // obs and next-obs are corrupted independently: some transitions have only one of them
  int only_obs = 0;
  for (int i = 0; i < n; ++i) only_obs += touched_obs(0, i) > 0 && touched_next(0, i) == 0;
  EXPECT_GT(only_obs, n / 10);
  // same seed, same bag; other seed, other bag
  EXPECT_EQ(corrupt_dataset(clean, o).data.obs, r.data.obs);
  o.seed = 8;
  EXPECT_NE(corrupt_dataset(clean, o).data.obs, r.data.obs);
}

TEST(Corrupt, AdversarialStaysInTheBoxAndLowersTheAttackersQ) {
  const Dataset clean = synthetic(600, 2);
  EdacConfig ec;
  ec.obs_dim = 4;
  ec.act_dim = 2;
  ec.hidden = {32, 32};
  ec.num_critics = 3;
  Edac attacker(ec, 0);
  // a little training so that Q depends on its inputs
  Rng rng(5);
  Batch b;
  for (int i = 0; i < 200; ++i) {
    b.obs.resize(4, 64);
    b.act.resize(2, 64);
    rng.fill_normal(b.obs, 0, 2);
    rng.fill_uniform(b.act, -1, 1);
    b.rew = b.obs.row(0) - b.act.row(1);
    b.next_obs = b.obs;
    b.done = MatF::Ones(1, 64);
    attacker.update(b);
  }
  CorruptionOptions o;
  o.elements = parse_elements("obs,act,dyn,rew");
  o.adversarial = true;
  o.rate = 0.3;
  o.scale = 1.0;
  o.pgd_iterations = 30;
  o.chunk = 100;  // several chunks
  const CorruptionResult r = corrupt_dataset(clean, o, &attacker);
  for (const auto& s : r.summary) {
    if (s.element == "rew") continue;
    EXPECT_LT(s.q_after, s.q_before) << s.element;
  }
  const VecF sd_obs = pop_std(clean.obs), sd_act = pop_std(clean.act), sd_next = pop_std(clean.next_obs);
  for (const auto& rec : r.records) {
    EXPECT_EQ(rec.mode, "adversarial");
    for (size_t k = 0; k < rec.dims.size(); ++k) {
      if (rec.field == "reward") {
        EXPECT_FLOAT_EQ(rec.corrupted[k], -1.0f * rec.clean[k]);  // r <- -eps r
        continue;
      }
      const VecF& sd = rec.field == "observation" ? sd_obs : rec.field == "action" ? sd_act : sd_next;
      EXPECT_LE(std::abs(rec.corrupted[k] - rec.clean[k]), sd(rec.dims[k]) * (1 + 1e-5f) + 1e-6f) << rec.field;
    }
  }
  EXPECT_THROW(corrupt_dataset(clean, o, nullptr), std::invalid_argument);
  EXPECT_THROW(parse_elements("obs,velocity"), std::invalid_argument);
}

namespace {
// a log whose transitions chain as a robot's do: next_obs[i] is obs[i + 1] within an episode of 50
Dataset chained(int n, uint64_t seed) {
  Dataset d;
  d.info.env = "hopper";
  Rng rng(seed);
  VecF o(4), a(2), o2(4);
  rng.fill_normal(o, 0, 2);
  for (int i = 0; i < n; ++i) {
    rng.fill_uniform(a, -1, 1);
    rng.fill_normal(o2, 0, 2);
    const bool last = i % 50 == 49;
    d.push(o, a, static_cast<float>(rng.normal()), o2, false, last, static_cast<uint32_t>(i / 50),
           static_cast<uint32_t>(i % 50));
    if (last)
      rng.fill_normal(o, 0, 2);  // a new episode starts elsewhere
    else
      o = o2;
  }
  d.shrink();
  return d;
}
}  // namespace

TEST(Corrupt, SensorProtocolCorruptsEachReadingWhereverTheLogHoldsIt) {
  const int n = 5000;
  const Dataset clean = chained(n, 3);
  for (const char* elements : {"obs", "dyn"}) {
    SCOPED_TRACE(elements);
    CorruptionOptions o;
    o.elements = parse_elements(elements);
    o.rate = 0.3;
    o.seed = 11;
    const CorruptionResult riql = corrupt_dataset(clean, o);
    o.protocol = CorruptProtocol::kSensor;
    const CorruptionResult sensor = corrupt_dataset(clean, o);
    // the same selection and noise; RIQL's leaves every copy clean
    ASSERT_EQ(riql.summary[0].corrupted, sensor.summary[0].corrupted);
    EXPECT_EQ(riql.summary[0].twins, 0u);
    const bool obs = std::string(elements) == "obs";
    size_t expect_twins = 0, riql_mismatch = 0;
    for (int i = 0; i + 1 < n; ++i) {
      if (i % 50 == 49) {
        // across an episode boundary nothing is copied
        EXPECT_TRUE(sensor.data.obs.col(i + 1) == riql.data.obs.col(i + 1));
        EXPECT_TRUE(sensor.data.next_obs.col(i) == riql.data.next_obs.col(i));
        continue;
      }
      // within an episode the two copies of a reading always agree under the sensor protocol
      EXPECT_TRUE(sensor.data.next_obs.col(i) == sensor.data.obs.col(i + 1)) << "transition " << i;
      riql_mismatch += riql.data.next_obs.col(i) != riql.data.obs.col(i + 1);
      expect_twins += obs ? sensor.data.obs.col(i + 1) != clean.obs.col(i + 1)
                          : sensor.data.next_obs.col(i) != clean.next_obs.col(i);
    }
    EXPECT_EQ(sensor.summary[0].twins, expect_twins);
    EXPECT_NEAR(static_cast<double>(expect_twins), 0.3 * n * 49 / 50, 4 * std::sqrt(n * 0.21));
    EXPECT_EQ(riql_mismatch, expect_twins) << "RIQL's protocol leaves each corrupted reading a clean copy";
    // one record per changed field, each matching the data
    EXPECT_EQ(sensor.records.size(), sensor.summary[0].corrupted + sensor.summary[0].twins);
    for (const auto& rec : sensor.records) {
      const MatF& f = field_of(sensor.data, rec.field);
      const MatF& c = field_of(clean, rec.field);
      for (size_t k = 0; k < rec.dims.size(); ++k) {
        EXPECT_EQ(f(rec.dims[k], rec.index), rec.corrupted[k]);
        EXPECT_EQ(c(rec.dims[k], rec.index), rec.clean[k]);
      }
    }
  }
  EXPECT_EQ(parse_protocol("sensor"), CorruptProtocol::kSensor);
  EXPECT_STREQ(protocol_name(parse_protocol("riql")), "riql");
  try {
    parse_protocol("twin");
    FAIL() << "twin accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "protocol: 'twin', expected riql or sensor");
  }
  // every element's name parses back to it, and a list keeps the fixed order obs, act, rew, dyn
  for (CorruptElement e : {CorruptElement::kObs, CorruptElement::kAct, CorruptElement::kRew, CorruptElement::kDyn})
    EXPECT_EQ(parse_elements(element_name(e)), std::vector<CorruptElement>{e});
  EXPECT_EQ(parse_elements("dyn,obs"), (std::vector<CorruptElement>{CorruptElement::kObs, CorruptElement::kDyn}));
}
