// rcfd_ros: a roscpp callback queue that runs each callback in the thread that delivers it.
//
// roscpp reads a TCP message in its network (poll) thread, queues the callback and wakes a spinner
// thread; a publish from the spinner is queued again and the network thread is woken to send it.
// With this queue a subscription's callback runs in the network thread itself and its publications
// go out from there: two thread handoffs fewer per message, which is most of a lockstep step on a
// small machine (bench/ros.sh). The callback then blocks that node's other network traffic while it
// runs, so it is for short callbacks only (a MuJoCo step, a policy step).
//
// In one process (a nodelet manager) an intra-process publication is delivered inside publish(),
// so the subscriber's callback runs in the publishing thread, while roscpp holds its topic
// manager's lock and the publication's: a node whose callbacks run here must never publish while
// it holds a lock that another of its threads takes, and must not publish a topic whose delivery
// called it (sim_node and policy_node send through an Outbox for both reasons, outbox.h). Then a
// state, its command and the next step run in one thread, one callback nested in the other.
//
// Nesting is bounded: a callback delivered while kMaxDepth inline callbacks already run in this
// thread goes to the fallback queue instead, so a publish/answer loop cannot recurse without end;
// so does a callback that is not ready or asks to be retried.
#pragma once

#include <ros/callback_queue.h>
#include <ros/callback_queue_interface.h>
#include <ros/ros.h>  // ros::getGlobalCallbackQueue

namespace rcfd_ros {

class InlineCallbackQueue : public ros::CallbackQueueInterface {
 public:
  /// fallback: where too deeply nested, not-ready and retried callbacks go (usually the global queue)
  explicit InlineCallbackQueue(ros::CallbackQueueInterface* fallback = ros::getGlobalCallbackQueue())
      : fallback_(fallback) {}

  /// inline callbacks that may run nested in one thread: a state delivered by sim_node's sending
  /// thread (1), the policy's command delivered back to sim_node (2), with room for a sending
  /// thread that is itself an inline callback and one node between them (a fault injector)
  static constexpr int kMaxDepth = 4;

  void addCallback(const ros::CallbackInterfacePtr& cb, uint64_t owner_id) override {
    if (depth_ >= kMaxDepth || !cb->ready()) {
      fallback_->addCallback(cb, owner_id);
      return;
    }
    ++depth_;
    ros::CallbackInterface::CallResult r;
    try {
      r = cb->call();
    } catch (...) {
      --depth_;
      throw;
    }
    --depth_;
    if (r == ros::CallbackInterface::TryAgain) fallback_->addCallback(cb, owner_id);
  }
  /// inline callbacks running in this thread now (across every InlineCallbackQueue)
  static int depth() { return depth_; }
  void removeByID(uint64_t owner_id) override { fallback_->removeByID(owner_id); }

 private:
  ros::CallbackQueueInterface* fallback_;
  static inline thread_local int depth_ = 0;
};

}  // namespace rcfd_ros
