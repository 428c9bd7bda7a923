// rcfd: the command-line tool's shared pieces (common.h).
#include "common.h"

#include <rcfd_core/env/env.h>
#include <rcfd_core/rcfd/runtime.h>
#include <rcfd_ros/bag_io.h>
#include <rospack/rospack.h>
#include <sys/wait.h>

#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>

namespace rcfd_cli {

std::atomic<bool> g_stop{false};

namespace {
void on_signal(int) { g_stop = true; }
}  // namespace

void install_stop_handlers() {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
}

void drop_roslaunch_args(int& argc, char** argv) {
  int kept = 1;
  for (int i = 1; i < argc; ++i)
    if (!(argv[i][0] == '_' && argv[i][1] == '_' && std::strstr(argv[i], ":="))) argv[kept++] = argv[i];
  argc = kept;
}

// rospack is asked quietly (ros::package::getPath prints rospack's errors when the package is not
// on the path, as when the workspace's setup.bash was not sourced)
std::string package_script(const std::string& file) {
  rospack::Rospack rp;
  rp.setQuiet(true);
  std::vector<std::string> search_path;
  std::string pkg;
  if (rp.getSearchPathFromEnv(search_path)) {
    rp.crawl(search_path, false);
    if (rp.find("rcfd_ros", pkg)) {
      const fs::path p = fs::path(pkg) / "scripts" / file;
      if (fs::exists(p)) return p.string();
    }
  }
  return std::string(RCFD_ROS_SOURCE_DIR) + "/scripts/" + file;
}

std::string command_line(int argc, char** argv) {
  std::string s = "rcfd";
  for (int i = 1; i < argc; ++i) s += std::string(" ") + argv[i];
  return s;
}

void add_json_flag(CLI::App* cmd, bool& json) { cmd->add_flag("--json", json, "print a one-line JSON summary last"); }

std::pair<std::string, int> run_capture(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return {"", -1};
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
  const int status = ::pclose(p);
  return {out, WIFEXITED(status) ? WEXITSTATUS(status) : -1};
}

std::string last_line(const std::string& s) {
  auto end = s.find_last_not_of("\n");
  if (end == std::string::npos) return "";
  auto begin = s.rfind('\n', end);
  return s.substr(begin == std::string::npos ? 0 : begin + 1, end - (begin == std::string::npos ? 0 : begin + 1) + 1);
}

std::string fmt_duration(double s) {
  char buf[32];
  if (s >= 3600)
    std::snprintf(buf, sizeof buf, "%dh%02dm", int(s / 3600), int(std::fmod(s, 3600) / 60));
  else
    std::snprintf(buf, sizeof buf, "%dm%02ds", int(s / 60), int(std::fmod(s, 60)));
  return buf;
}

rcfd::Dataset read_valid_bag(const std::string& path, std::vector<rcfd::CorruptionEntry>* records, double* dt) {
  rcfd_ros::BagReport rep;
  rcfd::Dataset d = rcfd_ros::read_transition_bag(path, &rep, records);
  if (!rep.ok()) throw UserError(path + ": the bag has errors (see rcfd inspect " + path + ")");
  if (dt) *dt = rep.dt;
  return d;
}

double control_period(const rcfd::Dataset& d, double bag_dt, const std::string& path) {
  if (rcfd::is_builtin_robot(d.info.env)) return rcfd::MujocoEnv(d.info.env).dt();
  if (!(bag_dt > 0) || !std::isfinite(bag_dt))
    throw UserError(path + ": robot '" + d.info.env +
                    "' is not built in and the bag's stamps give no control period (fewer than two transitions)");
  return bag_dt;
}

void require_model_channels(const rcfd::Dataset& d, const std::string& bag, const rcfd::RcfdRuntime& rt) {
  if (d.info.observation_names != rt.meta().obs_names)
    throw UserError(bag + ": observation channels differ from the model's (" + rt.meta().env + ")");
}

void require_out_dir(const std::string& out) {
  const fs::path out_dir = fs::absolute(out).parent_path();
  if (!fs::is_directory(out_dir))
    throw UserError("--out " + out + ": directory " + out_dir.string() + " does not exist");
}

}  // namespace rcfd_cli
