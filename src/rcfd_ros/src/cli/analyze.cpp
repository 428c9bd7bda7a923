// rcfd analyze: disentanglement and diagnosis metrics of an RCFD model on a transition bag: the
// mutual information of its causal and non-causal features, the GCAN's detection (against the
// bag's CorruptionRecords where it has them), a t-SNE export and plot.
#include <rcfd_core/analysis/analysis.h>
#include <rcfd_core/autodiff/seed.h>
#include <rcfd_core/data/bundle.h>
#include <rcfd_core/rcfd/gcan.h>
#include <rcfd_core/rcfd/repair.h>
#include <rcfd_core/rcfd/runtime.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>

#include "common.h"

namespace rcfd_cli {
namespace {

struct AnalyzeArgs {
  std::string model, bag, tsne_out, plot;
  int samples = 100, bootstrap = 500, tsne_points = 500, ksg_draws = 20;
  uint64_t seed = 0;
  bool json = false;
};

void validate(const AnalyzeArgs& a) {
  if (!a.plot.empty() && a.tsne_out.empty()) throw UserError("--plot needs --tsne-out");
  if (!fs::exists(a.model)) throw UserError("--model " + a.model + ": no such file");
  if (!fs::exists(a.bag)) throw UserError("--bag " + a.bag + ": no such file");
  if (a.samples < 10) throw UserError("--samples must be at least 10");
  if (a.ksg_draws < 1) throw UserError("--ksg-draws must be at least 1");
}

// `count` randomly chosen states of d, one per column, normalised as the policy sees them
rcfd::MatF sample_states(const rcfd::RcfdRuntime& rt, const rcfd::Dataset& d, int count, uint64_t seed) {
  rcfd::Rng rng(seed);
  rcfd::MatF states(d.obs_dim(), count);
  for (int k = 0; k < count; ++k) {
    const auto i = static_cast<Eigen::Index>(rng.index(static_cast<uint64_t>(d.size())));
    states.col(k) = ((d.obs.col(i) - rt.meta().obs_mean).array() / rt.meta().obs_std.array()).matrix();
  }
  return states;
}

// causal (c) and non-causal (n) features of `count` randomly chosen states of d, one per column
void sample_features(const rcfd::RcfdRuntime& rt, const rcfd::Dataset& d, int count, uint64_t seed, rcfd::MatD& c,
                     rcfd::MatD& n) {
  const int m = rt.latent();
  const rcfd::MatF states = sample_states(rt, d, count, seed);
  c.resize(m, count);
  n.resize(m, count);
  rcfd::VecF cf(m), nf(m);
  for (int k = 0; k < count; ++k) {
    rt.vae().features(states.col(k), cf, nf);
    c.col(k) = cf.cast<double>();
    n.col(k) = nf.cast<double>();
  }
}

void mutual_information(const AnalyzeArgs& a, const rcfd::RcfdRuntime& rt, const rcfd::Dataset& d, json& j) {
  rcfd::MatD c, n;
  sample_features(rt, d, a.samples, rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kAnalyzeStates), c, n);
  const rcfd::MiResult mi =
      rcfd::kde_mutual_information(c, n, a.bootstrap, rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kAnalyzeBootstrap));
  std::printf(
      "mutual information I(c; n): %.3f nats, 95%% CI [%.3f, %.3f], bootstrap sd %.3f (%d state pairs, %d resamples; "
      "bandwidths joint %.3f, c %.3f, n %.3f)\n",
      mi.mi, mi.ci_low, mi.ci_high, mi.boot_sd, mi.samples, mi.bootstrap, mi.h_joint, mi.h_c, mi.h_n);
  j["mutual_information"] = {{"nats", mi.mi},
                             {"ci95", {mi.ci_low, mi.ci_high}},
                             {"bootstrap_sd", mi.boot_sd},
                             {"samples", mi.samples},
                             {"bootstrap", mi.bootstrap},
                             {"bandwidth", {{"joint", mi.h_joint}, {"c", mi.h_c}, {"n", mi.h_n}}}};
  // the KSG estimator beside it: on the same pairs, and on ten times as many (its bias is small
  // where the KDE's grows with the dimension), the larger sample drawn --ksg-draws times from the
  // log (independent state samples; the first is the reported estimate): the spread of those draws
  // is the estimate's sampling spread. No bootstrap: a resample's repeated pairs sit at distance 0,
  // which KSG's nearest-neighbour counts cannot take.
  rcfd::MatD c_big, n_big;
  const int big = 10 * a.samples;
  const uint64_t ksg_seed = rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kAnalyzeKsgStates);
  sample_features(rt, d, big, ksg_seed, c_big, n_big);
  const double ksg = rcfd::ksg_mutual_information(c, n), ksg_big = rcfd::ksg_mutual_information(c_big, n_big);
  std::vector<double> draws{ksg_big};
  for (int r = 1; r < a.ksg_draws; ++r) {
    rcfd::MatD cr, nr;
    sample_features(rt, d, big, ksg_seed + 0x9e3779b97f4a7c15ULL * static_cast<uint64_t>(r), cr, nr);
    draws.push_back(rcfd::ksg_mutual_information(cr, nr));
  }
  std::vector<double> sorted = draws;
  std::sort(sorted.begin(), sorted.end());
  auto quantile = [&](double q) {  // linear interpolation between order statistics
    const double pos = q * static_cast<double>(sorted.size() - 1);
    const size_t lo = static_cast<size_t>(pos), hi = std::min(lo + 1, sorted.size() - 1);
    return sorted[lo] + (pos - static_cast<double>(lo)) * (sorted[hi] - sorted[lo]);
  };
  double mean = 0, var = 0;
  for (double v : draws) mean += v / static_cast<double>(draws.size());
  for (double v : draws) var += (v - mean) * (v - mean) / static_cast<double>(std::max<size_t>(draws.size() - 1, 1));
  std::printf(
      "mutual information I(c; n), KSG (k = 3): %.3f nats on the same %d pairs, %.3f on %d pairs (%d draws of %d "
      "pairs: mean %.3f, sd %.3f, 95%% range [%.3f, %.3f])\n",
      ksg, a.samples, ksg_big, big, a.ksg_draws, big, mean, std::sqrt(var), quantile(0.025), quantile(0.975));
  // the spread of each component: a collapsed n (spread near 0) makes any estimate small for the
  // trivial reason that n holds nothing
  auto spread = [](const rcfd::MatD& x) {
    const Eigen::VectorXd m = x.rowwise().mean();
    return Eigen::VectorXd(((x.colwise() - m).array().square().rowwise().mean()).sqrt());
  };
  const Eigen::VectorXd sc = spread(c_big), sn = spread(n_big);
  std::printf("feature spread (std of each component, %d states): c %.3f .. %.3f, n %.3f .. %.3f\n", big, sc.minCoeff(),
              sc.maxCoeff(), sn.minCoeff(), sn.maxCoeff());
  // how far the decoder moves with n: 0 when it ignores n (a counterfactual state is then the
  // state itself), at the encoder's means of the same states
  const rcfd::MatF states =
      sample_states(rt, d, std::min<int>(big, 500), rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kAnalyzeKsgStates));
  const double sensitivity = rt.vae().decoder_sensitivity_to_n(states);
  std::printf("decoder sensitivity to n: %.3f (%lld states)\n", sensitivity, static_cast<long long>(states.cols()));
  j["feature_spread"] = {{"c", std::vector<double>(sc.data(), sc.data() + sc.size())},
                         {"n", std::vector<double>(sn.data(), sn.data() + sn.size())},
                         {"c_mean", sc.mean()},
                         {"n_mean", sn.mean()},
                         {"samples", big}};
  j["decoder_sensitivity_to_n"] = sensitivity;
  j["mutual_information"]["ksg"] = {{"k", 3}, {"nats", ksg}, {"samples", a.samples}};
  j["mutual_information"]["ksg_large"] = {{"k", 3},
                                          {"nats", ksg_big},
                                          {"samples", big},
                                          {"draws", a.ksg_draws},
                                          {"draws_mean", mean},
                                          {"draws_sd", std::sqrt(var)},
                                          {"range95", {quantile(0.025), quantile(0.975)}}};
}

void action_check(const rcfd::ActionCheck& ac, json& j) {
  if (ac.empty()) return;
  std::printf(
      "inverse-dynamics action check (held-out synthetic corruption): recall %.3f, false alarms %.3f; GCAN %.3f, "
      "%.3f: %s\n",
      ac.check_recall, ac.check_false_alarm, ac.gcan_recall, ac.gcan_false_alarm,
      ac.used ? "the check judges the actions in training's repair" : "the GCAN judges the actions");
  j["action_check"] = {{"used", ac.used},
                       {"check_recall", ac.check_recall},
                       {"check_false_alarm", ac.check_false_alarm},
                       {"gcan_recall", ac.gcan_recall},
                       {"gcan_false_alarm", ac.gcan_false_alarm}};
}

// GCAN alone (the runtime's regime); with the action check but no duplicates; with the
// duplicate-state check; and with both checks (the passes with the check only where it was chosen)
void detection(const rcfd::Gcan& gcan, const rcfd::Dataset& d, const std::vector<rcfd::CorruptionEntry>& records,
               json& j) {
  struct Pass {
    bool dup, check;
    const char *key, *title;
  };
  const Pass passes[] = {
      {false, false, "detection_gcan_only", "diagnosis by the GCAN alone"},
      {false, true, "detection_with_action_check", "diagnosis by the GCAN and the action check, no duplicates"},
      {true, false, "detection_with_duplicates", "diagnosis with the duplicate-state check"},
      {true, true, "detection_with_duplicates_and_action_check",
       "diagnosis with the duplicate-state and action checks"}};
  for (const Pass& ps : passes) {
    if (ps.check && !gcan.action_check.used) continue;
    rcfd::RepairReport rr;
    rcfd::repair_dataset(gcan, d, &rr, records.empty() ? nullptr : &records, ps.dup, ps.check);
    j[ps.key] = json::parse(rr.json());
    std::printf("%s:\n", ps.title);
    for (const auto& e : rr.elements) {
      if (e.has_truth && e.truth > 0)
        std::printf(
            "  %-17s flagged %6zu of %zu, corrupted %6zu: precision %.3f recall %.3f F1 %.3f, repair RMSE %.3f -> "
            "%.3f\n",
            e.element.c_str(), e.flagged, e.checked, e.truth, e.precision, e.recall, e.f1, e.rmse_before, e.rmse_after);
      else
        std::printf("  %-17s flagged %6zu of %zu%s\n", e.element.c_str(), e.flagged, e.checked,
                    e.has_truth ? " (none corrupted)" : "");
    }
  }
}

// --tsne-out: c and n of --tsne-points states as CSV (kind,index,f0,f1,...)
void export_tsne(const AnalyzeArgs& a, const rcfd::RcfdRuntime& rt, const rcfd::Dataset& d, json& j) {
  rcfd::MatD tc, tn;
  sample_features(rt, d, a.tsne_points, rcfd::derive_seed(a.seed, rcfd::SeedPurpose::kAnalyzeTsne), tc, tn);
  const int m = rt.latent();
  std::string csv = "kind,index";
  for (int k = 0; k < m; ++k) csv += ",f" + std::to_string(k);
  csv += "\n";
  char buf[32];
  for (int which = 0; which < 2; ++which)
    for (Eigen::Index i = 0; i < tc.cols(); ++i) {
      csv += std::string(which == 0 ? "causal" : "non_causal") + "," + std::to_string(i);
      for (int k = 0; k < m; ++k) {
        std::snprintf(buf, sizeof buf, ",%.6g", which == 0 ? tc(k, i) : tn(k, i));
        csv += buf;
      }
      csv += "\n";
    }
  rcfd::write_file_atomic(a.tsne_out, csv);
  std::printf("wrote %s (%lld causal and %lld non-causal feature vectors)\n", a.tsne_out.c_str(),
              static_cast<long long>(tc.cols()), static_cast<long long>(tc.cols()));
  j["tsne_export"] = a.tsne_out;
}

// --plot: the t-SNE plot of the export
void plot_tsne(const AnalyzeArgs& a, json& j) {
  const std::string cmd =
      "/usr/bin/python3 '" + package_script("plot_tsne.py") + "' '" + a.tsne_out + "' '" + a.plot + "'";
  const int rc = std::system(cmd.c_str());
  if (rc != 0) throw UserError("t-SNE plot failed (" + cmd + "); needs python3-sklearn and python3-matplotlib");
  j["tsne_plot"] = a.plot;
}

int run_analyze(const AnalyzeArgs& a) {
  validate(a);
  const rcfd::RcfdRuntime rt(a.model);
  if (!rt.disentangled())
    throw UserError(a.model + ": trained without disentanglement (disentangle: false): no c and n to analyse");
  std::vector<rcfd::CorruptionEntry> records;
  const rcfd::Dataset d = read_valid_bag(a.bag, &records);
  require_model_channels(d, a.bag, rt);
  json j = {{"model", a.model}, {"bag", a.bag}, {"transitions", d.size()}, {"corruption_records", records.size()}};
  mutual_information(a, rt, d, j);
  if (rt.has_gcan()) {
    action_check(rt.gcan().action_check, j);
    detection(rt.gcan(), d, records, j);
  }
  if (!a.tsne_out.empty()) {
    export_tsne(a, rt, d, j);
    if (!a.plot.empty()) plot_tsne(a, j);
  }
  if (a.json) std::cout << j.dump() << std::endl;
  return 0;
}

}  // namespace

void add_analyze(CLI::App& app, Commands& commands) {
  auto a = std::make_shared<AnalyzeArgs>();
  auto* cmd =
      app.add_subcommand("analyze", "disentanglement and diagnosis metrics of an RCFD model on a transition bag");
  cmd->add_option("--model", a->model, "RCFD model bundle")->required();
  cmd->add_option("--bag", a->bag, "transition bag (with CorruptionRecords for detection metrics)")->required();
  cmd->add_option("--samples", a->samples, "state pairs for the mutual information")->capture_default_str();
  cmd->add_option("--bootstrap", a->bootstrap, "bootstrap resamples of the mutual information")->capture_default_str();
  cmd->add_option("--seed", a->seed, "seed of the state sample and the bootstrap")->capture_default_str();
  cmd->add_option(
         "--ksg-draws", a->ksg_draws,
         "independent samples of 10 x --samples states for the KSG estimate's spread (the first is the estimate)")
      ->capture_default_str();
  cmd->add_option("--tsne-out", a->tsne_out, "write c and n of --tsne-points states as CSV");
  cmd->add_option("--tsne-points", a->tsne_points, "states in the t-SNE export")->capture_default_str();
  cmd->add_option("--plot", a->plot, "t-SNE plot (PNG) of the export, via scripts/plot_tsne.py");
  add_json_flag(cmd, a->json);
  commands.push_back({cmd, [a](const std::string&) { return run_analyze(*a); }});
}

}  // namespace rcfd_cli
