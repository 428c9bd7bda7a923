// rcfd_core: the offline repair of a transition log by a trained GCAN (gcan.h), in episode order,
// with the duplicate-state check and the inverse-dynamics action check (action_check.h); its
// report in repair_metrics.h.
#pragma once

#include <vector>

#include "rcfd_core/data/corrupt.h"
#include "rcfd_core/data/dataset.h"
#include "rcfd_core/rcfd/gcan.h"
#include "rcfd_core/rcfd/repair_metrics.h"

namespace rcfd {

/// Diagnoses and repairs a dataset in episode order, returning the repaired copy. With `truth`, fills
/// precision/recall/F1 and repair errors.
///
/// duplicates: a transition log stores every state twice, as one transition's next observation
/// and the next transition's observation. Two copies that agree bit for bit are clean (random or
/// adversarial noise would make them differ); when they differ the GCAN decides which one fits
/// the dynamics worse, and that one takes the other's value (or both are repaired when neither
/// fits); the context of each step (its past) then holds the decided states. false: every copy
/// is judged by the GCAN alone, as at runtime, in a context of logged values (the calibration's
/// regime: GCAN repairs are not accurate enough to feed back without one false alarm breeding
/// the next).
///
/// action_check: where g.action_check was chosen over the GCAN's action diagnosis at training
/// (ActionCheck::used), it judges the actions of the transitions whose two states are trusted,
/// the GCAN the others. With duplicates a state is trusted when it is known exactly (copies that
/// agree, or a corrupted copy replaced by the clean one); without, when the GCAN flags none of
/// its channels (the state and the next state as logged; an episode's first state, taken as
/// logged, counts as trusted). false: the GCAN judges every action.
Dataset repair_dataset(const Gcan& g, const Dataset& d, RepairReport* report,
                       const std::vector<CorruptionEntry>* truth = nullptr, bool duplicates = true,
                       bool action_check = true);

}  // namespace rcfd
