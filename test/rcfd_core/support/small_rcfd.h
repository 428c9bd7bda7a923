// Shared set-up of the RCFD tests: a small RCFD configuration with one hidden layer everywhere.
#pragma once

#include <rcfd_core/rcfd/rcfd.h>

namespace rcfd_test {

/// RCFD for obs_dim states and act_dim actions: critics and actor with one hidden layer of
/// `hidden` units, encoder and decoder with one of `vae_hidden`; everything else the defaults
inline rcfd::RcfdConfig small_rcfd_config(int obs_dim, int act_dim, int hidden, int vae_hidden) {
  rcfd::RcfdConfig cfg;
  cfg.iql.obs_dim = obs_dim;
  cfg.iql.act_dim = act_dim;
  cfg.iql.hidden = {hidden};
  cfg.actor_hidden = {hidden};
  cfg.encoder_hidden = {vae_hidden};
  cfg.decoder_hidden = {vae_hidden};
  return cfg;
}

}  // namespace rcfd_test
