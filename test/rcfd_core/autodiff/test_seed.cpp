// derive_seed: the generators one run draws together never share a seed.
#include <gtest/gtest.h>
#include <rcfd_core/autodiff/seed.h>

#include <set>
#include <vector>

using namespace rcfd;

namespace {
void expect_distinct(const std::vector<SeedPurpose>& together, const char* what) {
  for (uint64_t seed = 0; seed < 2000; ++seed) {
    std::set<uint64_t> seen;
    for (SeedPurpose p : together)
      EXPECT_TRUE(seen.insert(derive_seed(seed, p)).second) << what << ", run seed " << seed;
  }
}
}  // namespace

TEST(DeriveSeed, TheStreamsOfOneRunAreDistinct) {
  // rcfd train (RCFD draws every one of these; the other algorithms the first two). The GCAN's
  // initialisation shares kAlgorithm's stream (seed.h says why); it differs from every other one.
  expect_distinct({SeedPurpose::kAlgorithm, SeedPurpose::kMinibatch, SeedPurpose::kRcfdModel,
                   SeedPurpose::kRcfdDynamics, SeedPurpose::kRcfdMask, SeedPurpose::kRcfdPrior,
                   SeedPurpose::kGcanTraining, SeedPurpose::kActionCheck, SeedPurpose::kActionCheckModel},
                  "training");
  expect_distinct({SeedPurpose::kGcanModel, SeedPurpose::kMinibatch, SeedPurpose::kRcfdModel,
                   SeedPurpose::kRcfdDynamics, SeedPurpose::kRcfdMask, SeedPurpose::kRcfdPrior,
                   SeedPurpose::kGcanTraining, SeedPurpose::kActionCheck, SeedPurpose::kActionCheckModel},
                  "training (GCAN)");
  expect_distinct({SeedPurpose::kAlgorithm, SeedPurpose::kCollectAgent, SeedPurpose::kCollectEpisodes,
                   SeedPurpose::kCollectEvaluation},
                  "collection");
  expect_distinct({SeedPurpose::kAnalyzeStates, SeedPurpose::kAnalyzeBootstrap, SeedPurpose::kAnalyzeTsne,
                   SeedPurpose::kAnalyzeKsgStates},
                  "analysis");
  expect_distinct({SeedPurpose::kAlgorithm, SeedPurpose::kMinibatch, SeedPurpose::kSequenceDropout},
                  "training (DT, RDT)");
}

TEST(DeriveSeed, IsAFunctionOfTheRunSeed) {
  EXPECT_EQ(derive_seed(7, SeedPurpose::kGcanModel), derive_seed(7, SeedPurpose::kGcanModel));
  EXPECT_NE(derive_seed(7, SeedPurpose::kGcanModel), derive_seed(8, SeedPurpose::kGcanModel));
}
