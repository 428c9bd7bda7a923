// InlineCallbackQueue: a ready callback runs at once in the adding thread; one nested too deep,
// not ready or retried goes to the fallback queue, where it still runs (nothing is lost).
// Outbox: messages prepared under a mutex leave without it, one sender at a time, in the order
// they were prepared; an answer delivered inside a send waits for the sending call.
#include <gtest/gtest.h>
#include <rcfd_ros/inline_callback_queue.h>
#include <rcfd_ros/outbox.h>

#include <functional>
#include <mutex>
#include <stdexcept>
#include <thread>
#include <vector>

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

TEST(InlineQueue, NestedCallbacksRunInlineUpToTheDepthBound) {
  // an answer/reply loop inside one thread: each callback adds the next one while it runs
  ros::CallbackQueue fallback;
  rcfd_ros::InlineCallbackQueue q(&fallback);
  constexpr int D = rcfd_ros::InlineCallbackQueue::kMaxDepth;
  int depth = 0, max_depth = 0, total = 0, max_inline = 0;
  std::function<void()> add_next;
  add_next = [&] {
    auto cb = boost::make_shared<Cb>();
    cb->body = [&] {
      ++depth;
      max_depth = std::max(max_depth, depth);
      max_inline = std::max(max_inline, rcfd_ros::InlineCallbackQueue::depth());
      if (++total < 100) add_next();
      --depth;
      return ros::CallbackInterface::Success;
    };
    q.addCallback(cb, 7);
  };
  add_next();
  EXPECT_EQ(total, D);  // D nested inline, the next one deferred
  EXPECT_EQ(rcfd_ros::InlineCallbackQueue::depth(), 0);
  while (!fallback.isEmpty()) fallback.callAvailable();
  EXPECT_EQ(total, 100);
  // a deferred callback run by the fallback's spinner nests D more inline: D + 1, never 100
  EXPECT_LE(max_depth, D + 1);
  EXPECT_EQ(max_inline, D);
}

TEST(InlineQueue, AThrowingCallbackLeavesTheDepthAsItWas) {
  ros::CallbackQueue fallback;
  rcfd_ros::InlineCallbackQueue q(&fallback);
  auto cb = boost::make_shared<Cb>();
  cb->body = []() -> ros::CallbackInterface::CallResult { throw std::runtime_error("boom"); };
  EXPECT_THROW(q.addCallback(cb, 1), std::runtime_error);
  EXPECT_EQ(rcfd_ros::InlineCallbackQueue::depth(), 0);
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

// the lockstep loop in one thread: sending state k delivers its answer in the same thread, which
// asks for state k + 1 while state k is still being sent. The answer must not nest a second send
// (the publication that called it is locked): the outer call sends state k + 1 after state k.
TEST(Outbox, AnAnswerInTheSendingThreadWaitsForTheSendingCall) {
  std::mutex mu;
  rcfd_ros::Outbox out;
  std::vector<int> sent, answers_pending;
  int sending = 0, max_sending = 0;
  std::function<void(int)> add_state;
  // as sim_node's send: the next state for each answer that came (mutex held)
  const std::function<bool()> more = [&] {
    if (answers_pending.empty()) return false;
    const int k = answers_pending.front();
    answers_pending.erase(answers_pending.begin());
    add_state(k + 1);
    return true;
  };
  auto answer = [&](int k) {  // the policy's command, delivered back to the simulator
    std::unique_lock<std::mutex> lock(mu);
    answers_pending.push_back(k);
    out.send(lock, more);  // busy: returns at once, the outer call steps on it
  };
  add_state = [&](int k) {
    out.add([&, k] {
      // sent without the mutex: the answer takes it
      ASSERT_TRUE(mu.try_lock()) << "state " << k << " sent with the mutex held";
      mu.unlock();
      max_sending = std::max(max_sending, ++sending);
      sent.push_back(k);
      if (k < 50) answer(k);
      --sending;
    });
  };
  std::unique_lock<std::mutex> lock(mu);
  add_state(0);
  out.send(lock, more);
  EXPECT_TRUE(lock.owns_lock());
  ASSERT_EQ(sent.size(), 51u);
  for (int k = 0; k <= 50; ++k) EXPECT_EQ(sent[static_cast<size_t>(k)], k);
  EXPECT_EQ(max_sending, 1);  // no send nested in another
  EXPECT_TRUE(out.empty());
  EXPECT_TRUE(answers_pending.empty());
}

// two threads preparing messages under one mutex: whoever sends, they leave in the order they
// were prepared (one sender at a time), and none is lost
TEST(Outbox, ConcurrentSendersKeepThePreparedOrder) {
  std::mutex mu, rec;
  rcfd_ros::Outbox out;
  std::vector<int> sent;
  int next = 0;
  auto worker = [&] {
    for (int i = 0; i < 2000; ++i) {
      std::unique_lock<std::mutex> lock(mu);
      const int k = next++;
      out.add([&, k] {
        std::lock_guard<std::mutex> l(rec);
        sent.push_back(k);
      });
      out.send(lock);
    }
  };
  std::thread a(worker), b(worker);
  a.join();
  b.join();
  ASSERT_EQ(sent.size(), 4000u);
  for (int k = 0; k < 4000; ++k) ASSERT_EQ(sent[static_cast<size_t>(k)], k);
}

TEST(Outbox, AThrowingPublicationReleasesTheSenderRole) {
  std::mutex mu;
  rcfd_ros::Outbox out;
  int sent = 0;
  std::unique_lock<std::mutex> lock(mu);
  out.add([] { throw std::runtime_error("publish failed"); });
  EXPECT_THROW(out.send(lock), std::runtime_error);
  EXPECT_TRUE(lock.owns_lock());
  out.add([&] { ++sent; });
  out.send(lock);
  EXPECT_EQ(sent, 1);
}

}  // namespace
