// rcfd_ros: the main() of a plain node.
#pragma once

#include <ros/ros.h>
#include <ros/xmlrpc_manager.h>
#include <semaphore.h>
#include <signal.h>

#include <atomic>
#include <cstdio>
#include <exception>
#include <thread>

namespace rcfd_ros {

namespace detail {

inline sem_t& stop_semaphore() {
  static sem_t s;
  return s;
}
inline std::atomic<bool>& stop_signalled() {
  static std::atomic<bool> b{false};
  return b;
}

/// SIGINT and SIGTERM (roslaunch, `kill`, systemd, docker) both stop the node: the handler only
/// posts a semaphore (async-signal-safe); Stopper's thread does the shutdown.
inline void on_stop_signal(int) {
  stop_signalled() = true;
  sem_post(&stop_semaphore());
}

/// Shuts roscpp down when a stop signal arrives, faster and in a bounded time.
///
/// roscpp's own path (its SIGINT handler) asks its network thread to shut down, which first
/// unbinds six slave-API functions from its XML-RPC server; each unbind waits for the server
/// thread to leave a 100 ms select() it holds a lock through, and on a loaded machine the
/// shutting-down thread loses that race again and again (up to 1.2 s measured beside the test
/// suite, against 0.2 s idle). Here the XML-RPC server is stopped first (one wait of at most
/// 100 ms), so the unbinds that follow never wait; ros::shutdown() then unregisters every topic
/// and service from the master through XML-RPC client calls, which work without the server.
/// spin() returns once ros::shutdown() is done, and the node saves what it holds.
class Stopper {
 public:
  Stopper() {
    sem_init(&stop_semaphore(), 0, 0);
    struct sigaction sa = {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    thread_ = std::thread([] {
      while (sem_wait(&stop_semaphore()) != 0) {
      }
      if (!stop_signalled()) return;  // the node ended by itself
      ros::XMLRPCManager::instance()->shutdown();
      ros::shutdown();
    });
  }
  ~Stopper() {
    sem_post(&stop_semaphore());  // wakes the thread if no signal came (it then does nothing)
    thread_.join();
  }
  Stopper(const Stopper&) = delete;
  Stopper& operator=(const Stopper&) = delete;

 private:
  std::thread thread_;
};

}  // namespace detail

/// ros::init as `name` (without roscpp's SIGINT handler: detail::Stopper handles SIGINT and
/// SIGTERM), then run() (which builds the node and spins); an exception from it is fatal: logged
/// as "<name>: <what>", exit status 1.
template <typename Run>
int node_main(int argc, char** argv, const char* name, Run&& run) {
  ros::init(argc, argv, name, ros::init_options::NoSigintHandler);
  const detail::Stopper stopper;
  try {
    run();
  } catch (const std::exception& e) {
    // a node that failed while being built has lost its last NodeHandle, and with it roscpp and
    // rosconsole (ros::shutdown): then only stderr is left to say why
    if (ros::isStarted())
      ROS_FATAL("%s: %s", name, e.what());
    else
      std::fprintf(stderr, "[FATAL] %s: %s\n", name, e.what());
    return 1;
  }
  return 0;
}

}  // namespace rcfd_ros
