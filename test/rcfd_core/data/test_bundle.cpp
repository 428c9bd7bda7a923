// Model bundle: round trips, layout, and refusal of truncated, corrupted and wrong-version files.
#include <gtest/gtest.h>
#include <rcfd_core/data/bundle.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

using namespace rcfd;
namespace fs = std::filesystem;

namespace {
struct TmpDir {
  fs::path path;
  TmpDir() {
    path = fs::temp_directory_path() / ("rcfd_bundle_test_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(path);
  }
  ~TmpDir() { fs::remove_all(path); }
  std::string file(const std::string& n) const { return (path / n).string(); }
};

std::string read_all(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
void write_all(const std::string& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out << s;
}

std::string load_error(const std::string& p) {
  try {
    Bundle::load(p);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(Bundle, RoundTripGivesBitIdenticalOutputs) {
  TmpDir d;
  Rng rng(1);
  Mlp m("actor", MlpConfig{11, {64, 64}, 3, Activation::kRelu, Activation::kTanh, true, 1});
  m.init(rng);
  ParamList p;
  m.collect(p);
  Bundle b;
  b.put(p);
  b.metadata["algo"] = "iql";
  b.metadata["obs_names"] = R"(["a/position","a/velocity"])";
  b.save(d.file("m.rcfd"));
  EXPECT_FALSE(fs::exists(d.file("m.rcfd") + ".tmp." + std::to_string(::getpid())));

  const Bundle r = Bundle::load(d.file("m.rcfd"));
  EXPECT_EQ(r.meta("algo"), "iql");
  EXPECT_EQ(r.meta("obs_names"), b.metadata["obs_names"]);
  EXPECT_EQ(r.meta("rcfd.format_version"), std::to_string(kBundleFormatVersion));
  Mlp m2("actor", m.config());
  ParamList p2;
  m2.collect(p2);
  r.get(p2);
  VecF x = VecF::Random(11), y1(3), y2(3);
  m.infer(x, y1);
  m2.infer(x, y2);
  EXPECT_EQ(std::memcmp(y1.data(), y2.data(), 3 * sizeof(float)), 0);
  for (size_t i = 0; i < p.size(); ++i)
    EXPECT_EQ(std::memcmp(p[i]->value.data(), p2[i]->value.data(), p[i]->value.size() * sizeof(float)), 0)
        << p[i]->name;
}

TEST(Bundle, SafetensorsLayoutIsRowMajorWithMathShape) {
  TmpDir d;
  Bundle b;
  MatF w(2, 3);
  w << 1, 2, 3, 4, 5, 6;
  b.tensors["w"] = w;
  b.save(d.file("w.rcfd"));
  const std::string s = read_all(d.file("w.rcfd"));
  uint64_t n;
  std::memcpy(&n, s.data(), 8);
  EXPECT_EQ(n % 8, 0u);
  const std::string header = s.substr(8, n);
  EXPECT_NE(header.find(R"("w":{"data_offsets":[0,24],"dtype":"F32","shape":[2,3]})"), std::string::npos) << header;
  float data[6];
  std::memcpy(data, s.data() + 8 + n, sizeof data);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(data[i], float(i + 1));  // C order
}

TEST(Bundle, RefusesTruncatedCorruptedAndWrongVersionFiles) {
  TmpDir d;
  Bundle b;
  b.tensors["w"] = MatF::Constant(4, 4, 0.25f);
  b.save(d.file("ok.rcfd"));
  const std::string good = read_all(d.file("ok.rcfd"));

  write_all(d.file("trunc.rcfd"), good.substr(0, good.size() - 7));
  std::string e = load_error(d.file("trunc.rcfd"));
  EXPECT_NE(e.find("trunc.rcfd"), std::string::npos) << e;
  EXPECT_NE(e.find("checksum"), std::string::npos) << e;

  write_all(d.file("tiny.rcfd"), good.substr(0, 5));
  e = load_error(d.file("tiny.rcfd"));
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;

  write_all(d.file("head.rcfd"), good.substr(0, 40));
  e = load_error(d.file("head.rcfd"));
  EXPECT_NE(e.find("header length"), std::string::npos) << e;

  std::string flipped = good;
  flipped[flipped.size() - 3] ^= 0x10;
  write_all(d.file("flip.rcfd"), flipped);
  e = load_error(d.file("flip.rcfd"));
  EXPECT_NE(e.find("checksum mismatch"), std::string::npos) << e;

  std::string v2 = good;
  const std::string key = R"("rcfd.format_version":"1")";
  const auto pos = v2.find(key);
  ASSERT_NE(pos, std::string::npos);
  v2[pos + key.size() - 2] = '9';
  write_all(d.file("v9.rcfd"), v2);
  e = load_error(d.file("v9.rcfd"));
  EXPECT_NE(e.find("format version '9', expected 1"), std::string::npos) << e;

  e = load_error(d.file("missing.rcfd"));
  EXPECT_NE(e.find("cannot open"), std::string::npos) << e;
}

TEST(Bundle, GetRefusesMissingAndMisshapenTensors) {
  Bundle b;
  b.tensors["l.weight"] = MatF::Zero(3, 2);
  ParamF w("l.weight", 2, 3), missing("other", 1, 1);
  try {
    b.get({&w});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("expected 2x3, got 3x2"), std::string::npos) << e.what();
  }
  EXPECT_THROW(b.get({&missing}), std::runtime_error);
  ParamF dup("l.weight", 1, 1);
  EXPECT_THROW(b.put({&dup}), std::invalid_argument);
}

TEST(Bundle, AtomicWriteReplacesAndReportsBadPaths) {
  TmpDir d;
  write_file_atomic(d.file("f"), "one");
  write_file_atomic(d.file("f"), "two");
  EXPECT_EQ(read_all(d.file("f")), "two");
  try {
    write_file_atomic(d.file("no/such/dir/f"), "x");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no/such/dir/f"), std::string::npos);
  }
}
