// rcfd export: a model bundle's policy for other runtimes (ONNX).
#include <rcfd_core/serving/onnx.h>

#include <cstdio>
#include <iostream>

#include "common.h"

namespace rcfd_cli {
namespace {

struct ExportArgs {
  std::string model, onnx;
  bool json = false;
};

int run_export(const ExportArgs& a) {
  if (!fs::exists(a.model)) throw UserError("--model " + a.model + ": no such file");
  require_out_dir(a.onnx);
  const rcfd::FeedForward f = rcfd::export_onnx(a.model, a.onnx, RCFD_VERSION);
  const auto& last = f.layers.back();
  std::printf("%s: ONNX opset %d, input observation [batch, %ld], output action [batch, %ld], %zu layers\n",
              a.onnx.c_str(), rcfd::kOnnxOpset, static_cast<long>(f.obs_mean.size()),
              static_cast<long>(last.weight.rows()), f.layers.size());
  if (!f.omitted.empty()) std::printf("not in the graph: %s\n", f.omitted.c_str());
  if (a.json) {
    json layers = json::array();
    for (const auto& l : f.layers)
      layers.push_back({{"name", l.name}, {"in", l.weight.cols()}, {"out", l.weight.rows()}});
    std::cout << json{{"onnx", a.onnx},
                      {"model", a.model},
                      {"opset", rcfd::kOnnxOpset},
                      {"obs_dim", f.obs_mean.size()},
                      {"act_dim", last.weight.rows()},
                      {"layers", layers},
                      {"omitted", f.omitted}}
                     .dump()
              << std::endl;
  }
  return 0;
}

}  // namespace

void add_export(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<ExportArgs>();
  auto* cmd = app.add_subcommand("export", "write a model bundle's policy for other runtimes (ONNX)");
  cmd->add_option("--model", a->model, "model bundle (.rcfd)")->required();
  cmd->add_option("--onnx", a->onnx,
                  "ONNX model to write: observation [batch, obs_dim] -> action [batch, act_dim], normalisation and "
                  "clipping inside")
      ->required();
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string&) { return run_export(*a); }});
}

}  // namespace rcfd_cli
