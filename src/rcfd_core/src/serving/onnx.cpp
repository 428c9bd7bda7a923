// rcfd_core: ONNX export. The protobuf wire format is written directly (varints, length-delimited
// fields, little-endian floats): five message types of onnx.proto, no protobuf library.
#include "rcfd_core/serving/onnx.h"

#include <cstdint>
#include <cstring>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "rcfd_core/data/bundle.h"

namespace rcfd {

namespace {

// one protobuf message under construction
class Pb {
 public:
  void varint(uint64_t v) {
    while (v >= 0x80) {
      buf_.push_back(static_cast<char>((v & 0x7f) | 0x80));
      v >>= 7;
    }
    buf_.push_back(static_cast<char>(v));
  }
  void key(int field, int wire) { varint((static_cast<uint64_t>(field) << 3) | static_cast<uint64_t>(wire)); }
  Pb& i64(int field, int64_t v) {
    key(field, 0);
    varint(static_cast<uint64_t>(v));
    return *this;
  }
  Pb& bytes(int field, const std::string& s) {
    key(field, 2);
    varint(s.size());
    buf_ += s;
    return *this;
  }
  Pb& msg(int field, const Pb& m) { return bytes(field, m.buf_); }
  const std::string& str() const { return buf_; }

 private:
  std::string buf_;
};

// onnx.proto field numbers and enum values used here
enum : int {
  kModelIrVersion = 1,
  kModelProducerName = 2,
  kModelProducerVersion = 3,
  kModelDoc = 6,
  kModelGraph = 7,
  kModelOpset = 8,
  kModelMetadata = 14,
  kOpsetDomain = 1,
  kOpsetVersion = 2,
  kEntryKey = 1,
  kEntryValue = 2,
  kGraphNode = 1,
  kGraphName = 2,
  kGraphInitializer = 5,
  kGraphInput = 11,
  kGraphOutput = 12,
  kNodeInput = 1,
  kNodeOutput = 2,
  kNodeName = 3,
  kNodeOpType = 4,
  kNodeAttribute = 5,
  kAttrName = 1,
  kAttrInt = 3,
  kAttrType = 20,
  kAttrTypeInt = 2,
  kTensorDims = 1,
  kTensorDataType = 2,
  kTensorName = 8,
  kTensorRawData = 9,
  kFloat = 1,
  kValueName = 1,
  kValueType = 2,
  kTypeTensor = 1,
  kTensorElemType = 1,
  kTensorShape = 2,
  kShapeDim = 1,
  kDimValue = 1,
  kDimParam = 2,
};

// a float32 initializer, row-major (ONNX's layout); dims empty: a scalar
Pb tensor(const std::string& name, const std::vector<int64_t>& dims, const std::vector<float>& values) {
  Pb t;
  for (int64_t d : dims) t.i64(kTensorDims, d);
  t.i64(kTensorDataType, kFloat);
  t.bytes(kTensorName, name);
  std::string raw(values.size() * sizeof(float), '\0');
  std::memcpy(raw.data(), values.data(), raw.size());  // x86-64: little-endian, as ONNX's raw_data
  t.bytes(kTensorRawData, raw);
  return t;
}

std::vector<float> row_major(const MatF& m) {
  std::vector<float> v;
  v.reserve(static_cast<size_t>(m.size()));
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) v.push_back(m(r, c));
  return v;
}

Pb node(const std::string& op, const std::vector<std::string>& in, const std::string& out, const std::string& name) {
  Pb n;
  for (const auto& i : in) n.bytes(kNodeInput, i);
  n.bytes(kNodeOutput, out);
  n.bytes(kNodeName, name);
  n.bytes(kNodeOpType, op);
  return n;
}

// a float32 tensor [batch, width] (batch symbolic)
Pb value_info(const std::string& name, int64_t width) {
  Pb batch, w, shape, tt, type, v;
  batch.bytes(kDimParam, "batch");
  w.i64(kDimValue, width);
  shape.msg(kShapeDim, batch).msg(kShapeDim, w);
  tt.i64(kTensorElemType, kFloat).msg(kTensorShape, shape);
  type.msg(kTypeTensor, tt);
  v.bytes(kValueName, name).msg(kValueType, type);
  return v;
}

}  // namespace

std::string onnx_model(const FeedForward& f, const std::vector<std::pair<std::string, std::string>>& metadata,
                       const std::string& doc, const std::string& producer_version) {
  const Eigen::Index od = f.obs_mean.size();
  if (od == 0 || f.obs_std.size() != od || f.layers.empty())
    throw std::invalid_argument("onnx export: the graph needs a normalisation of its input and at least one layer");
  Pb graph;
  graph.bytes(kGraphName, "rcfd_policy");
  graph.msg(kGraphInitializer, tensor("obs_mean", {od}, std::vector<float>(f.obs_mean.data(), f.obs_mean.data() + od)));
  graph.msg(kGraphInitializer, tensor("obs_std", {od}, std::vector<float>(f.obs_std.data(), f.obs_std.data() + od)));
  graph.msg(kGraphNode, node("Sub", {"observation", "obs_mean"}, "centred", "normalise_sub"));
  graph.msg(kGraphNode, node("Div", {"centred", "obs_std"}, "x0", "normalise_div"));
  std::string x = "x0";
  Eigen::Index width = od;
  for (size_t k = 0; k < f.layers.size(); ++k) {
    const FeedForward::Layer& l = f.layers[k];
    if (l.weight.cols() != width)
      throw std::invalid_argument("onnx export: layer " + l.name + " takes " + std::to_string(l.weight.cols()) +
                                  " inputs, the layer before gives " + std::to_string(width));
    if (l.bias.size() != 0 && l.bias.size() != l.weight.rows())
      throw std::invalid_argument("onnx export: layer " + l.name + " has a bias of the wrong size");
    const std::string w = l.name + ".weight", b = l.name + ".bias", y = "h" + std::to_string(k);
    graph.msg(kGraphInitializer, tensor(w, {l.weight.rows(), l.weight.cols()}, row_major(l.weight)));
    std::vector<std::string> in{x, w};
    if (l.bias.size() > 0) {
      graph.msg(kGraphInitializer,
                tensor(b, {l.bias.size()}, std::vector<float>(l.bias.data(), l.bias.data() + l.bias.size())));
      in.push_back(b);
    }
    Pb gemm = node("Gemm", in, l.activation == Activation::kNone ? y : y + ".linear", l.name);
    Pb trans;
    trans.bytes(kAttrName, "transB").i64(kAttrInt, 1).i64(kAttrType, kAttrTypeInt);
    gemm.msg(kNodeAttribute, trans);
    graph.msg(kGraphNode, gemm);
    if (l.activation == Activation::kRelu)
      graph.msg(kGraphNode, node("Relu", {y + ".linear"}, y, l.name + ".relu"));
    else if (l.activation == Activation::kTanh)
      graph.msg(kGraphNode, node("Tanh", {y + ".linear"}, y, l.name + ".tanh"));
    else if (l.activation != Activation::kNone)
      throw std::invalid_argument("onnx export: layer " + l.name + " has an activation other than ReLU or tanh");
    x = y;
    width = l.weight.rows();
  }
  // the command rule: clipped to [-1, 1]
  graph.msg(kGraphInitializer, tensor("action_min", {}, {-1.0f}));
  graph.msg(kGraphInitializer, tensor("action_max", {}, {1.0f}));
  graph.msg(kGraphNode, node("Clip", {x, "action_min", "action_max"}, "action", "command_clip"));
  graph.msg(kGraphInput, value_info("observation", od));
  graph.msg(kGraphOutput, value_info("action", width));

  Pb model, opset;
  opset.bytes(kOpsetDomain, "").i64(kOpsetVersion, kOnnxOpset);
  model.i64(kModelIrVersion, kOnnxIrVersion);
  model.bytes(kModelProducerName, "rcfd");
  model.bytes(kModelProducerVersion, producer_version);
  model.bytes(kModelDoc, doc);
  model.msg(kModelGraph, graph);
  model.msg(kModelOpset, opset);
  for (const auto& [k, v] : metadata) {
    Pb e;
    e.bytes(kEntryKey, k).bytes(kEntryValue, v);
    model.msg(kModelMetadata, e);
  }
  return model.str();
}

FeedForward export_onnx(const std::string& bundle_path, const std::string& out_path,
                        const std::string& producer_version) {
  const LoadedPolicy p(bundle_path);
  FeedForward f;
  try {
    f = p.feed_forward();
  } catch (const std::exception& e) {
    throw std::runtime_error("model bundle " + bundle_path + ": " + e.what());
  }
  const PolicyMeta& m = p.meta();
  const std::vector<std::pair<std::string, std::string>> meta = {
      {"rcfd.algo", m.algo},
      {"rcfd.env", m.env},
      {"rcfd.kind", m.kind},
      {"rcfd.observation_names", nlohmann::json(m.obs_names).dump()},
      {"rcfd.action_names", nlohmann::json(m.act_names).dump()},
      {"rcfd.omitted", f.omitted},
      {"rcfd.source", bundle_path},
  };
  const std::string doc = "rcfd policy (" + m.algo + ", " + m.env + ", " + m.kind +
                          "): action = clip(mlp((observation - obs_mean) / obs_std), -1, 1)" +
                          (f.omitted.empty() ? std::string() : "; not in the graph: " + f.omitted);
  write_file_atomic(out_path, onnx_model(f, meta, doc, producer_version));
  return f;
}

}  // namespace rcfd
