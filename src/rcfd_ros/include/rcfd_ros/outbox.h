// rcfd_ros: publications prepared under a node's lock and sent after it is released, by one
// thread at a time, in the order they were prepared.
//
// Why: in one process (a nodelet manager) roscpp delivers a publication to its intra-process
// subscribers inside publish(), and with an InlineCallbackQueue the subscriber's callback runs
// right there, in the publishing thread, while roscpp holds its topic manager's lock and the
// publication's own. A node that publishes while it holds its mutex then deadlocks with any other
// thread that waits for that mutex inside such a delivery; a node whose callback publishes the
// topic that is being delivered to it deadlocks on the publication's lock. The nodes therefore
// prepare their messages under their mutex into an Outbox and send them with the mutex released:
// an answer that comes back in the same thread while they are sent (policy_node's command to
// sim_node's state) finds the Outbox busy and leaves its own messages to the sending call, which
// sends them after the current ones, further up the same stack. No publication nests in another
// of the same node, and a lockstep loop in one process runs in one thread without a queue between
// the nodes (docs/ros.md#speed).
#pragma once

#include <ros/publisher.h>

#include <functional>
#include <mutex>
#include <utility>
#include <vector>

namespace rcfd_ros {

class Outbox {
 public:
  /// with the node's mutex held: `msg` is sent on `pub` by the next send()
  template <class M>
  void add(const ros::Publisher& pub, boost::shared_ptr<M> msg) {
    items_.emplace_back([pub, msg] { pub.publish(msg); });
  }
  /// with the node's mutex held: `f` (a publication that is not a plain message, e.g. a tf) runs
  /// in the next send(), without the mutex
  void add(std::function<void()> f) { items_.push_back(std::move(f)); }
  bool empty() const { return items_.empty(); }

  /// `lock` holds the node's mutex. Sends everything added, with the mutex released while it does;
  /// then calls `more` under the mutex, which may add further messages (e.g. the lockstep steps of
  /// commands that arrived meanwhile) and returns whether it did, and sends those too, until
  /// nothing is left. Returns with the mutex held. A call while another one sends (further up in
  /// this thread, or in another thread) returns at once: that one sends these messages as well,
  /// after those before them.
  void send(std::unique_lock<std::mutex>& lock, const std::function<bool()>& more = {}) {
    if (sending_) return;
    sending_ = true;
    std::vector<std::function<void()>> out;
    for (;;) {
      if (items_.empty() && !(more && more())) break;
      if (items_.empty()) continue;
      out.swap(items_);
      lock.unlock();
      try {
        for (auto& f : out) f();
      } catch (...) {
        lock.lock();
        sending_ = false;
        throw;
      }
      out.clear();
      lock.lock();
    }
    sending_ = false;
  }

 private:
  std::vector<std::function<void()>> items_;
  bool sending_ = false;
};

}  // namespace rcfd_ros
