// InlineCallbackQueue: a ready callback runs at once in the adding thread; a re-entrant, not-ready
// or retried one goes to the fallback queue, where it still runs (nothing is lost).
#include <gtest/gtest.h>
#include <rcfd_ros/inline_callback_queue.h>

#include <functional>

namespace {

struct Cb : ros::CallbackInterface {
  std::function<CallResult()> body;
  bool is_ready = true;
  int calls = 0;
  CallResult call() override {
    ++calls;
    return body ? body() : Success;
  }
  bool ready() override { return is_ready; }
};

TEST(InlineQueue, ReadyCallbackRunsAtOnceInTheAddingThread) {
  ros::CallbackQueue fallback;
  rcfd_ros::InlineCallbackQueue q(&fallback);
  auto cb = boost::make_shared<Cb>();
  q.addCallback(cb, 1);
  EXPECT_EQ(cb->calls, 1);
  EXPECT_TRUE(fallback.isEmpty());
}

TEST(InlineQueue, NotReadyAndTryAgainGoToTheFallback) {
  ros::CallbackQueue fallback;
  rcfd_ros::InlineCallbackQueue q(&fallback);
  auto later = boost::make_shared<Cb>();
  later->is_ready = false;
  q.addCallback(later, 1);
  EXPECT_EQ(later->calls, 0);
  auto retry = boost::make_shared<Cb>();
  bool first = true;
  retry->body = [&] {
    const bool f = first;
    first = false;
    return f ? ros::CallbackInterface::TryAgain : ros::CallbackInterface::Success;
  };
  q.addCallback(retry, 2);
  EXPECT_EQ(retry->calls, 1);
  later->is_ready = true;
  fallback.callAvailable();
  EXPECT_EQ(later->calls, 1);
  EXPECT_EQ(retry->calls, 2);
}

TEST(InlineQueue, ReentrantCallbacksAreDeferredNotNested) {
  // an answer/reply loop inside one thread: each callback adds the next one while it runs
  ros::CallbackQueue fallback;
  rcfd_ros::InlineCallbackQueue q(&fallback);
  int depth = 0, max_depth = 0, total = 0;
  std::function<void()> add_next;
  add_next = [&] {
    auto cb = boost::make_shared<Cb>();
    cb->body = [&] {
      ++depth;
      max_depth = std::max(max_depth, depth);
      if (++total < 100) add_next();
      --depth;
      return ros::CallbackInterface::Success;
    };
    q.addCallback(cb, 7);
  };
  add_next();
  EXPECT_EQ(total, 1);  // the second was deferred
  while (!fallback.isEmpty()) fallback.callAvailable();
  EXPECT_EQ(total, 100);
  // a deferred callback run by the fallback's spinner may run one more inline: depth 2, never 100
  EXPECT_LE(max_depth, 2);
}

TEST(InlineQueue, RemoveByIdReachesTheFallback) {
  ros::CallbackQueue fallback;
  rcfd_ros::InlineCallbackQueue q(&fallback);
  auto later = boost::make_shared<Cb>();
  later->is_ready = false;
  q.addCallback(later, 3);
  q.removeByID(3);
  later->is_ready = true;
  fallback.callAvailable();
  EXPECT_EQ(later->calls, 0);
}

}  // namespace
