// The fuzz targets' smoke run inside make test: every target on each input of its seed corpus
// (test/fuzz/corpus/<target>/), on each input that once broke a reader (test/fuzz/regressions/
// <target>/, one file per crash that make fuzz found), and on a fixed number of random mutations
// of the seeds (bit flips, interesting bytes and integers, insertions, deletions, duplicated
// ranges, truncation, splices of two seeds). Deterministic: the mutations follow a fixed seed, so
// a failure here fails everywhere; RCFD_FUZZ_SMOKE_RUNS (default 400) sets the mutations per
// target. The coverage-guided, sanitized search is make fuzz (test/fuzz/README.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "fuzz_targets.h"

namespace fs = std::filesystem;

namespace {

std::vector<std::string> inputs_in(const fs::path& dir) {
  std::vector<std::string> files;
  if (!fs::is_directory(dir)) return files;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_regular_file() && e.path().filename().string()[0] != '.') files.push_back(e.path().string());
  std::sort(files.begin(), files.end());
  return files;
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string mutate(std::string s, const std::vector<std::string>& seeds, std::mt19937_64& rng) {
  auto pick = [&rng](size_t n) { return n ? std::uniform_int_distribution<size_t>(0, n - 1)(rng) : 0; };
  const int edits = 1 + static_cast<int>(pick(4));
  for (int e = 0; e < edits; ++e) {
    if (s.empty()) s = "x";
    const size_t at = pick(s.size());
    switch (pick(8)) {
      case 0:
        s[at] = static_cast<char>(s[at] ^ (1 << pick(8)));
        break;
      case 1: {
        static const char interesting[] = {0, 1, 0x7f, static_cast<char>(0x80), static_cast<char>(0xff), ' ', '-'};
        s[at] = interesting[pick(sizeof interesting)];
        break;
      }
      case 2: {  // a 4- or 8-byte integer at a random place: lengths and counts live in such fields
        static const uint64_t ints[] = {0, 1, 0x7fffffff, 0xffffffff, 0x80000000, 0xffffffffffffffffULL, 1ULL << 40};
        const uint64_t v = ints[pick(7)];
        const size_t w = pick(2) ? 4 : 8;
        for (size_t i = 0; i < w && at + i < s.size(); ++i) s[at + i] = static_cast<char>((v >> (8 * i)) & 0xff);
        break;
      }
      case 3:
        s.insert(at, pick(16) + 1, static_cast<char>(pick(256)));
        break;
      case 4:
        s.erase(at, pick(std::min<size_t>(s.size() - at, 64)) + 1);
        break;
      case 5: {
        const size_t len = pick(std::min<size_t>(s.size() - at, 64)) + 1;
        s.insert(pick(s.size()), s.substr(at, len));
        break;
      }
      case 6:
        s.resize(at);
        break;
      default: {  // splice: this input's head, another seed's tail
        const std::string& o = seeds[pick(seeds.size())];
        if (!o.empty()) s = s.substr(0, at) + o.substr(std::min(at, o.size() - 1));
        break;
      }
    }
  }
  return s;
}

class FuzzSmoke : public ::testing::TestWithParam<std::string> {};

TEST_P(FuzzSmoke, SeedsRegressionsAndMutations) {
  const rcfd_fuzz::Target& t = rcfd_fuzz::target(GetParam());
  const fs::path dir = RCFD_FUZZ_DIR;
  auto run = [&t](const std::string& bytes, const std::string& what) {
    try {
      t.run(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    } catch (const std::exception& e) {
      ADD_FAILURE() << what << ": " << e.what();
      return false;
    }
    return true;
  };
  const auto seeds_files = inputs_in(dir / "corpus" / t.name);
  ASSERT_FALSE(seeds_files.empty()) << "no seed corpus in " << (dir / "corpus" / t.name);
  std::vector<std::string> seeds;
  for (const auto& f : seeds_files) {
    seeds.push_back(read_bytes(f));
    run(seeds.back(), "seed " + f);
  }
  for (const auto& f : inputs_in(dir / "regressions" / t.name)) run(read_bytes(f), "regression input " + f);
  const char* env = std::getenv("RCFD_FUZZ_SMOKE_RUNS");
  const long runs = env ? std::strtol(env, nullptr, 10) : 400;
  std::mt19937_64 rng(0x5eed);
  // each input is written before it runs: one that crashes the process is left there, for a
  // reproducer (fuzz_<target> FILE) and a regression file
  const fs::path keep = fs::path(::testing::TempDir()) / ("rcfd-fuzz-smoke-" + std::string(t.name));
  for (long i = 0; i < runs; ++i) {
    const std::string in = mutate(seeds[static_cast<size_t>(i) % seeds.size()], seeds, rng);
    std::ofstream(keep, std::ios::binary) << in;
    if (!run(in, "mutation " + std::to_string(i) + " (" + std::to_string(in.size()) + " bytes)")) {
      ADD_FAILURE() << "the input is in " << keep;
      return;
    }
  }
  fs::remove(keep);
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzSmoke,
                         ::testing::Values("transition_bag", "raw_log", "bundle", "config", "joint_state"),
                         [](const auto& info) { return info.param; });

TEST(FuzzSmoke, EveryTargetHasASeedCorpus) {
  for (const auto& t : rcfd_fuzz::targets())
    EXPECT_FALSE(inputs_in(fs::path(RCFD_FUZZ_DIR) / "corpus" / t.name).empty()) << t.name;
  EXPECT_THROW(rcfd_fuzz::target("no_such_target"), std::invalid_argument);
}

}  // namespace
