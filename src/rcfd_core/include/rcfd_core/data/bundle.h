// rcfd_core: model bundles (*.rcfd) and other named-tensor files.
//
// File format: safetensors (https://huggingface.co/docs/safetensors), so numpy/torch users can
// open our files with a dozen lines of Python:
//
//   bytes 0..7        N, unsigned 64-bit little-endian: length of the JSON header
//   bytes 8..8+N-1    JSON header (UTF-8, padded with spaces to a multiple of 8 bytes):
//                       { "__metadata__": { "<key>": "<string value>", ... },
//                         "<tensor name>": { "dtype": "F32", "shape": [rows, cols],
//                                            "data_offsets": [begin, end] }, ... }
//   bytes 8+N..       raw tensor data, little-endian float32, each tensor ROW-MAJOR (C order)
//                     at [begin, end) relative to the start of the data section
//
// A matrix is stored with its mathematical shape: a Linear weight W (out x in) has shape
// [out, in] exactly like PyTorch's nn.Linear.weight. rcfd's own metadata keys:
//   rcfd.format          "rcfd-bundle"
//   rcfd.format_version  kBundleFormatVersion as a decimal string; other versions are refused
//   rcfd.checksum        "crc32:<8 hex digits>" over the data section followed by the header JSON
//                        without this key (serialised with sorted keys, no whitespace)
// Everything else (algorithm, hyperparameters, channel names, normalisation...) is free-form
// string metadata, JSON-encoded where structured.
//
// Writes are atomic: a temporary file in the same directory, fsync, then rename.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "rcfd_core/nn/layers.h"

namespace rcfd {

constexpr int kBundleFormatVersion = 1;

class Bundle {
 public:
  std::map<std::string, MatF> tensors;
  std::map<std::string, std::string> metadata;

  /// Writes atomically; throws std::runtime_error naming the file on any I/O failure.
  void save(const std::string& path) const;
  /// Reads and validates (size, header, offsets, dtype, version, checksum); throws
  /// std::runtime_error naming the file and what was expected.
  static Bundle load(const std::string& path);

  const MatF& tensor(const std::string& name) const;
  const std::string& meta(const std::string& key) const;
  bool has_meta(const std::string& key) const { return metadata.count(key) > 0; }

  /// Refuses network sizes read from metadata before anything is allocated with them: each size
  /// must be in [1, 2^24], and `layers` (the widths of consecutive layers, input first) may not
  /// need a weight matrix larger than the values this bundle holds (a corrupted width would
  /// otherwise allocate gigabytes before the tensors are compared). Throws std::runtime_error
  /// naming `what` and the sizes.
  void check_layer_sizes(const std::string& what, const std::vector<int64_t>& layers) const;
  /// the number of float values in all tensors
  uint64_t num_values() const;

  /// Stores every parameter under its name (names must be unique).
  void put(const ParamList& params);
  /// Copies stored tensors into the parameters; refuses missing names and shape mismatches.
  void get(const ParamList& params) const;
};

/// The value stored under rcfd.checksum: "crc32:<8 hex digits>" over `data` (the data section)
/// followed by `header_json` (the header without that key, serialised with sorted keys and no
/// whitespace, as nlohmann::json::dump() writes it). For tools that rewrite a header.
std::string bundle_checksum(const std::string& data, const std::string& header_json);

/// Writes `bytes` to `path` atomically (temporary file + fsync + rename).
void write_file_atomic(const std::string& path, const std::string& bytes);

}  // namespace rcfd
