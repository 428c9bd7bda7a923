// rcfd_core: a policy's feed-forward graph as an ONNX model (`rcfd export --onnx`).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "rcfd_core/serving/policy.h"

namespace rcfd {

/// The ONNX opset and IR version of the models written (opset 13: Clip takes its bounds as inputs)
constexpr int kOnnxOpset = 13;
constexpr int kOnnxIrVersion = 7;

/// The serialised ONNX ModelProto of `f`: input "observation" float32 [batch, obs_dim], output
/// "action" float32 [batch, act_dim]; nodes Sub and Div (the normalisation), one Gemm per layer
/// (transB = 1, the weights as stored: out x in) with Relu or Tanh after it, Clip to [-1, 1].
/// `metadata` becomes the model's metadata_props, `doc` its doc_string.
std::string onnx_model(const FeedForward& f, const std::vector<std::pair<std::string, std::string>>& metadata,
                       const std::string& doc, const std::string& producer_version);

/// The policy of the bundle at `bundle_path` as an ONNX model at `out_path` (written atomically).
/// Metadata: the algorithm, robot, kind, the observation and action channel names (JSON lists) and
/// what the graph leaves out of the served policy. Returns the graph written.
FeedForward export_onnx(const std::string& bundle_path, const std::string& out_path,
                        const std::string& producer_version);

}  // namespace rcfd
