// rcfd_core: model bundle read/write (safetensors container, see bundle.h).
#include "rcfd_core/data/bundle.h"

#include <fcntl.h>
#include <unistd.h>
#include <zlib.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace rcfd {

using nlohmann::json;

namespace {
constexpr const char* kChecksumKey = "rcfd.checksum";

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw std::runtime_error("model bundle " + path + ": " + what);
}

uint32_t crc(uint32_t c, const std::string& s) {
  return static_cast<uint32_t>(crc32(c, reinterpret_cast<const Bytef*>(s.data()), static_cast<uInt>(s.size())));
}

std::string checksum_of(const std::string& data, const json& header_without_checksum) {
  return bundle_checksum(data, header_without_checksum.dump());
}
}  // namespace

std::string bundle_checksum(const std::string& data, const std::string& header_json) {
  const uint32_t c = crc(crc(0, data), header_json);
  char buf[16];
  std::snprintf(buf, sizeof buf, "%08x", c);
  return std::string("crc32:") + buf;
}

void write_file_atomic(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t w = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (w < 0) {
      if (errno == EINTR) continue;
      const std::string err = std::strerror(errno);
      ::close(fd);
      ::unlink(tmp.c_str());
      throw std::runtime_error("cannot write " + path + ": " + err);
    }
    done += static_cast<size_t>(w);
  }
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
    throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string err = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw std::runtime_error("cannot rename " + tmp + " to " + path + ": " + err);
  }
}

void Bundle::save(const std::string& path) const {
  std::string data;
  json header = json::object();
  json meta = json::object();
  for (const auto& [k, v] : metadata)
    if (k != kChecksumKey) meta[k] = v;
  meta["rcfd.format"] = "rcfd-bundle";
  meta["rcfd.format_version"] = std::to_string(kBundleFormatVersion);
  for (const auto& [name, m] : tensors) {
    if (name == "__metadata__") fail(path, "tensor name '__metadata__' is reserved");
    const size_t begin = data.size();
    // row-major float32 little-endian (x86-64 is little-endian)
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      for (Eigen::Index j = 0; j < m.cols(); ++j) {
        const float f = m(i, j);
        data.append(reinterpret_cast<const char*>(&f), sizeof f);
      }
    header[name] = {{"dtype", "F32"}, {"shape", {m.rows(), m.cols()}}, {"data_offsets", {begin, data.size()}}};
  }
  header["__metadata__"] = meta;
  header["__metadata__"][kChecksumKey] = checksum_of(data, [&] {
    json h = header;
    h["__metadata__"].erase(kChecksumKey);
    return h;
  }());
  std::string hs = header.dump();
  while (hs.size() % 8 != 0) hs.push_back(' ');
  std::string out;
  const uint64_t n = hs.size();
  out.append(reinterpret_cast<const char*>(&n), 8);
  out += hs;
  out += data;
  write_file_atomic(path, out);
}

Bundle Bundle::load(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string bytes = ss.str();
  if (bytes.size() < 8)
    fail(path,
         "file is " + std::to_string(bytes.size()) + " bytes, expected at least an 8-byte header length (truncated?)");
  uint64_t n = 0;
  std::memcpy(&n, bytes.data(), 8);
  if (n < 2 || n > bytes.size() - 8)
    fail(path, "header length " + std::to_string(n) + " exceeds the file's " + std::to_string(bytes.size() - 8) +
                   " remaining bytes (truncated, or not a safetensors/rcfd file)");
  json header;
  try {
    header = json::parse(bytes.substr(8, n));
  } catch (const std::exception& e) {
    fail(path, std::string("header is not valid JSON: ") + e.what());
  }
  if (!header.is_object() || !header.contains("__metadata__") || !header["__metadata__"].is_object())
    fail(path, "header has no __metadata__ object (not an rcfd bundle)");
  const std::string data = bytes.substr(8 + n);
  Bundle b;
  const json& meta = header["__metadata__"];
  for (auto it = meta.begin(); it != meta.end(); ++it) {
    if (!it.value().is_string()) fail(path, "metadata '" + it.key() + "' is not a string");
    b.metadata[it.key()] = it.value().get<std::string>();
  }
  if (b.metadata["rcfd.format"] != "rcfd-bundle") fail(path, "metadata rcfd.format is not 'rcfd-bundle'");
  if (b.metadata["rcfd.format_version"] != std::to_string(kBundleFormatVersion))
    fail(path, "format version '" + b.metadata["rcfd.format_version"] + "', expected " +
                   std::to_string(kBundleFormatVersion) + " (written by another rcfd version)");
  json h = header;
  h["__metadata__"].erase(kChecksumKey);
  const std::string want = b.metadata[kChecksumKey], got = checksum_of(data, h);
  if (want != got) fail(path, "checksum mismatch: stored '" + want + "', computed '" + got + "' (file corrupted)");
  for (auto it = header.begin(); it != header.end(); ++it) {
    if (it.key() == "__metadata__") continue;
    const json& t = it.value();
    const std::string where = "tensor '" + it.key() + "'";
    if (!t.is_object() || !t.contains("dtype") || !t["dtype"].is_string() || t["dtype"] != "F32")
      fail(path, where + ": expected dtype F32");
    std::vector<int64_t> shape;
    std::vector<uint64_t> off;
    try {
      shape = t.at("shape").get<std::vector<int64_t>>();
      off = t.at("data_offsets").get<std::vector<uint64_t>>();
    } catch (const std::exception& e) {
      fail(path, where + ": expected a shape and data offsets, lists of integers (" + e.what() + ")");
    }
    if (shape.size() > 2 || off.size() != 2) fail(path, where + ": expected a 1-D or 2-D shape and two data offsets");
    const int64_t rows = shape.empty() ? 1 : shape[0], cols = shape.size() == 2 ? shape[1] : 1;
    if (rows < 0 || cols < 0) fail(path, where + ": negative shape");
    // the product of the shape must fit the data (checked before it is computed: it may overflow)
    const uint64_t max_values = data.size() / sizeof(float);
    if (cols > 0 && static_cast<uint64_t>(rows) > max_values / static_cast<uint64_t>(cols))
      fail(path, where + ": shape " + shape_str(rows, cols) + " holds more values than the " +
                     std::to_string(data.size()) + " data bytes");
    if (off[1] < off[0] || off[1] > data.size() ||
        off[1] - off[0] != static_cast<uint64_t>(rows * cols) * sizeof(float))
      fail(path, where + ": data offsets [" + std::to_string(off[0]) + ", " + std::to_string(off[1]) +
                     ") do not fit shape " + shape_str(rows, cols) + " in " + std::to_string(data.size()) +
                     " data bytes");
    MatF m(rows, cols);
    const char* p = data.data() + off[0];
    for (int64_t i = 0; i < rows; ++i)
      for (int64_t j = 0; j < cols; ++j, p += sizeof(float)) std::memcpy(&m(i, j), p, sizeof(float));
    b.tensors.emplace(it.key(), std::move(m));
  }
  return b;
}

uint64_t Bundle::num_values() const {
  uint64_t n = 0;
  for (const auto& [name, t] : tensors) n += static_cast<uint64_t>(t.size());
  return n;
}

void Bundle::check_layer_sizes(const std::string& what, const std::vector<int64_t>& layers) const {
  auto list = [&] {
    std::string l;
    for (int64_t w : layers) l += (l.empty() ? "" : ", ") + std::to_string(w);
    return "[" + l + "]";
  };
  if (layers.size() > 64) throw std::runtime_error(what + ": " + std::to_string(layers.size()) + " layers, at most 64");
  for (int64_t w : layers)
    if (w < 1 || w > (int64_t{1} << 24)) throw std::runtime_error(what + ": sizes " + list() + " outside [1, 2^24]");
  const uint64_t have = num_values();
  for (size_t i = 0; i + 1 < layers.size(); ++i)
    if (static_cast<uint64_t>(layers[i]) * static_cast<uint64_t>(layers[i + 1]) > have)
      throw std::runtime_error(what + ": sizes " + list() + " need a " + std::to_string(layers[i]) + " x " +
                               std::to_string(layers[i + 1]) + " weight, more values than the bundle's " +
                               std::to_string(have));
}

const MatF& Bundle::tensor(const std::string& name) const {
  auto it = tensors.find(name);
  if (it == tensors.end()) throw std::runtime_error("model bundle: missing tensor '" + name + "'");
  return it->second;
}

const std::string& Bundle::meta(const std::string& key) const {
  auto it = metadata.find(key);
  if (it == metadata.end()) throw std::runtime_error("model bundle: missing metadata '" + key + "'");
  return it->second;
}

void Bundle::put(const ParamList& params) {
  for (const ParamF* p : params) {
    if (p->name.empty()) throw std::invalid_argument("Bundle::put: a parameter has no name");
    if (!tensors.emplace(p->name, p->value).second)
      throw std::invalid_argument("Bundle::put: duplicate parameter name '" + p->name + "'");
  }
}

void Bundle::get(const ParamList& params) const {
  for (ParamF* p : params) {
    const MatF& m = tensor(p->name);
    if (m.rows() != p->value.rows() || m.cols() != p->value.cols())
      shape_error("model bundle tensor '" + p->name + "'", shape_str(p->value.rows(), p->value.cols()), m.rows(),
                  m.cols());
    p->value = m;
  }
}

}  // namespace rcfd
