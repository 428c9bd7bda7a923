// rcfd_core (private): RCFD's entry in the algorithm table: its data stage (train or load the
// GCAN diagnoser, repair the log with it) and the algorithm that learns from the repaired log.
#pragma once

#include "rcfd_core/pipeline/registry.h"

namespace rcfd {

AlgorithmSetup make_rcfd_setup(const Dataset& log, const TrainOptions& o, TrainResult& res);

}  // namespace rcfd
