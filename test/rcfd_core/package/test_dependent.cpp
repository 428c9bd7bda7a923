// rcfd_core as another catkin package uses it: a small program compiled against the installed
// headers with nothing but find_package(catkin COMPONENTS rcfd_core) must build, load a bundle,
// serve commands and exit cleanly (the headers' ABI depends on definitions and flags that the
// package exports).
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

namespace fs = std::filesystem;

namespace {
std::pair<std::string, int> run(const std::string& cmd) {
  std::string out;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return {"popen failed", -1};
  std::array<char, 4096> buf;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  const int status = ::pclose(p);
  return {out, WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status)};
}
}  // namespace

TEST(DependentPackage, BuildsAndServesAgainstTheExportedHeaders) {
  const fs::path build = fs::temp_directory_path() / ("rcfd_dependent_" + std::to_string(::getpid()));
  fs::remove_all(build);
  fs::create_directories(build);
  const std::string env = "PATH=/usr/bin:/bin:$PATH ";
  auto [cfg, cfg_rc] = run(env + "cmake -S " RCFD_DEPENDENT_DIR " -B " + build.string() +
                           " -DCMAKE_BUILD_TYPE=Release -DCMAKE_PREFIX_PATH=" RCFD_DEVEL_DIR);
  ASSERT_EQ(cfg_rc, 0) << cfg;
  auto [make, make_rc] = run(env + "cmake --build " + build.string());
  ASSERT_EQ(make_rc, 0) << make;
  auto [out, rc] = run((build / "dependent").string() + " " RCFD_SHIPPED_BUNDLE);
  EXPECT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("command "), std::string::npos) << out;
  fs::remove_all(build);
}
