// rcfd_ros: a roscpp callback queue that runs each callback in the thread that delivers it.
//
// roscpp reads a TCP message in its network (poll) thread, queues the callback and wakes a spinner
// thread; a publish from the spinner is queued again and the network thread is woken to send it.
// With this queue a subscription's callback runs in the network thread itself and its publications
// go out from there: two thread handoffs fewer per message, which is most of a lockstep step on a
// small machine (bench/ros.sh). The callback then blocks that node's other network traffic while it
// runs, so it is for short callbacks only (a MuJoCo step, a policy step). It is for subscriptions
// fed over TCP only: roscpp delivers an intra-process message from its publish queue while it
// holds its topic manager's lock, so an inline callback that waits for a lock held by a thread
// that is publishing deadlocks (the nodelets keep their manager's queue for that reason).
//
// A callback delivered while another inline callback runs in the same thread (an intra-process
// publication answered in the same process) goes to the fallback queue instead, so a publish/answer
// loop inside one process cannot recurse; so does a callback that is not ready or asks to be retried.
#pragma once

#include <ros/callback_queue.h>
#include <ros/callback_queue_interface.h>
#include <ros/ros.h>  // ros::getGlobalCallbackQueue

namespace rcfd_ros {

class InlineCallbackQueue : public ros::CallbackQueueInterface {
 public:
  /// fallback: where re-entrant, not-ready and retried callbacks go (usually the global queue)
  explicit InlineCallbackQueue(ros::CallbackQueueInterface* fallback = ros::getGlobalCallbackQueue())
      : fallback_(fallback) {}

  void addCallback(const ros::CallbackInterfacePtr& cb, uint64_t owner_id) override {
    thread_local bool inside = false;
    if (inside || !cb->ready()) {
      fallback_->addCallback(cb, owner_id);
      return;
    }
    inside = true;
    const ros::CallbackInterface::CallResult r = cb->call();
    inside = false;
    if (r == ros::CallbackInterface::TryAgain) fallback_->addCallback(cb, owner_id);
  }
  void removeByID(uint64_t owner_id) override { fallback_->removeByID(owner_id); }

 private:
  ros::CallbackQueueInterface* fallback_;
};

}  // namespace rcfd_ros
