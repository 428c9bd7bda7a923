// The episode structure of a transition log: previous and next transitions within episodes (an
// episode's start, its end and a gap in its steps), and states certified by their duplicates.
#include <gtest/gtest.h>
#include <rcfd_core/rcfd/episode_index.h>

using namespace rcfd;

namespace {
// episode 0: steps 0, 1, 2; episode 1: steps 0, 1; episode 2: steps 0 and 2 (step 1 missing).
// Each state is logged twice (next_obs of one transition, obs of the next) and agrees, except the
// next observation of transition 1.
Dataset small_log() {
  const uint32_t ep[] = {0, 0, 0, 1, 1, 2, 2}, st[] = {0, 1, 2, 0, 1, 0, 2};
  Dataset d;
  d.reset(1, 1, 7);
  for (int i = 0; i < 7; ++i) {
    VecF o(1), o2(1);
    o(0) = static_cast<float>(10 * ep[i] + st[i]);
    o2(0) = o(0) + 1;
    d.push(o, VecF::Zero(1), 0.0f, o2, false, false, ep[i], st[i]);
  }
  d.next_obs(0, 1) += 0.5f;
  return d;
}
}  // namespace

TEST(EpisodeIndex, LinksTransitionsWithinEpisodes) {
  const Dataset d = small_log();
  const EpisodeIndex idx(d);
  const int64_t prev[] = {-1, 0, 1, -1, 3, -1, -1}, next[] = {1, 2, -1, 4, -1, -1, -1};
  const std::vector<int64_t> p = previous_index(d);
  ASSERT_EQ(p.size(), 7u);
  for (int i = 0; i < 7; ++i) {
    EXPECT_EQ(idx.prev(i), prev[i]) << i;
    EXPECT_EQ(idx.next(i), next[i]) << i;
    EXPECT_EQ(p[static_cast<size_t>(i)], prev[i]) << i;
  }
}

TEST(EpisodeIndex, CertifiesStatesWhoseDuplicatesAgree) {
  const Dataset d = small_log();
  const EpisodeIndex idx(d);
  EXPECT_TRUE(same_state(d.next_obs, 0, d.obs, 1));
  EXPECT_FALSE(same_state(d.next_obs, 1, d.obs, 2));
  // 0: no past, its next state agrees; 1: its next state differs from its duplicate; 2: its state
  // differs (and it ends the episode); 3: both agree; 4, 5, 6: the last of their episodes (5's
  // successor is missing), so their next state has no duplicate
  const bool certified[] = {true, false, false, true, false, false, false};
  for (int i = 0; i < 7; ++i) EXPECT_EQ(idx.certified(d, i), certified[i]) << i;
  const std::vector<Eigen::Index> among = idx.certified_among(d, {6, 3, 1, 0});
  EXPECT_EQ(among, (std::vector<Eigen::Index>{3, 0}));
}
