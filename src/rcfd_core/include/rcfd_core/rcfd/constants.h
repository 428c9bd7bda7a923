// rcfd_core: the named constants of RCFD's diagnosis and repair (the GCAN, its training and
// calibration, the inverse-dynamics action check, the offline repair and the runtime): feature and
// score clips, calibration factors, threshold factors and the rates of the training regimes. Each
// says what it is and where its value comes from. The types are those the arithmetic uses (float or
// double): changing one changes the results.
#pragma once

#include <cstddef>

namespace rcfd {

// ---- inputs ----

/// Normalised GCAN inputs (a channel's value less its median, over its robust spread; see
/// kIqrPerStd) are clipped to [-kFeatureClip, kFeatureClip], at training, in the offline repair and
/// at runtime: clean values lie well inside, and a wild corruption (a reward replaced by
/// U[-30, 30]) cannot dominate the network's input. A design choice, not fitted.
constexpr float kFeatureClip = 10.0f;

/// The interquartile range of a standard normal (2 z_0.75 = 2 x 0.6745): IQR / kIqrPerStd is the
/// robust standard deviation of the GCAN's per-channel normalisation.
constexpr float kIqrPerStd = 1.349f;

/// Added to that robust standard deviation so that a constant channel (e.g. an unused action)
/// does not divide by zero; small against any moving channel's spread.
constexpr float kScaleFloor = 1e-3f;

// ---- scores (GDN's robust normalisation, gcan.h) ----

/// Added to a channel's error IQR in its score (err - median) / (IQR + kIqrEpsilon), as GDN's
/// reference code does (epsilon 1e-2), for channels the GCAN predicts almost exactly.
constexpr float kIqrEpsilon = 0.01f;

/// A channel's score enters its element's mean clipped to [0, kScoreClip] (robust units): one
/// wild channel cannot carry a whole element over its threshold, and a channel that fits better
/// than its median does not pull the mean down. A design choice, not fitted.
constexpr float kScoreClip = 10.0f;

/// A threshold (or a threshold factor) below this is taken as this when dividing by it: a
/// degenerate calibration (a channel with no held-out spread) must not divide by zero.
constexpr float kThresholdFloor = 1e-3f;

/// The second opinion (Gcan::diagnose_in_better_past) compares two pasts by the sum over the
/// channels of score / threshold, each clipped to [0, kMisfitRatioClip]: a channel ten times
/// over its threshold is wrong either way and must not decide the comparison alone.
constexpr float kMisfitRatioClip = 10.0f;

// ---- calibration (calibration.h) ----

/// Half the false-alarm budget goes to the element score, half to single channels (split over
/// the element's channels); the action check splits its budget the same way.
constexpr double kFalseAlarmSplit = 0.5;

/// `low` of a channel (inside a flagged element, the channel is repaired above it) is this
/// quantile of its clean held-out scores: an element that is flagged repairs its channels that
/// deviate more than 90 % of clean ones.
constexpr double kLowQuantile = 0.9;

/// Calibration uses the held-out transitions certified clean by their duplicate states when at
/// least this many are (else all held-out transitions, with robust fences). A design choice, not
/// fitted: the empirical quantiles at the false-alarm rate (2 % by default) need a few hundred.
constexpr size_t kMinCleanCalibration = 200;

/// Scores of an uncertifiable channel are shifted absolute errors, |N(0, s)| + c. Their median
/// sits at 0.674 s above c: the median of |N(0, 1)|, z_0.75 = 0.6745.
constexpr double kHalfNormalMedian = 0.674;

/// ... and their first quartile at 0.319 s (z_0.625 = 0.3186), so Q50 - Q25 = 0.355 s: the fence
/// reads s = (Q50 - Q25) / kHalfNormalLowerHalf from the lower half, which corruption (always in
/// the upper tail) barely moves.
constexpr float kHalfNormalLowerHalf = 0.355f;

/// The IQR of |N(0, s)| is 0.831 s (z_0.875 - z_0.625 = 1.150 - 0.319); from the lower half it is
/// (Q50 - Q25) x 0.831 / 0.355 = (Q50 - Q25) x 2.34: the error spread of a channel whose upper tail
/// may hold corrupted values (actions, rewards).
constexpr float kHalfNormalIqrPerLowerHalf = 2.34f;

// ---- training (gcan_training.h) ----

/// Training uses the transitions whose states are certified clean by their duplicates when they
/// are at least 1 / kCertifiedShareDivisor of the training transitions (else all of them).
constexpr size_t kCertifiedShareDivisor = 5;

/// Of the samples that hide observation senders (GcanConfig::sender_drop), this share hides the
/// whole observation (a flagged observation predicted from the past and the action); the rest
/// hide a random subset of channels.
constexpr double kWholeObservationShare = 0.5;

/// In the random-subset regime each observation channel is hidden with this probability, equal to
/// the paper's corruption rate.
constexpr double kHideChannelRate = 0.3;

/// The probability that a training sample hides the action (the regime of an episode's first
/// state, whose previous action is unknown). A design choice, not fitted.
constexpr double kHideActionRate = 0.1;

/// The GCAN's gradient is clipped to this global norm at every step.
constexpr double kGcanGradClip = 1.0;

/// The initial prior edges A0 = sigmoid(theta), drawn from their Beta priors, are clipped to
/// [kPriorEdgeMin, kPriorEdgeMax] so that no logit starts saturated.
constexpr double kPriorEdgeMin = 0.05, kPriorEdgeMax = 0.95;

/// Added inside the logarithms of the Beta prior term, log(A0 + eps) and log(1 - A0 + eps): A0 is a
/// sigmoid and may round to 0 or 1 in float.
constexpr double kPriorLogEpsilon = 1e-6;

/// The repair weights alpha_j are fitted on held-out clean states with synthetic corruption: each
/// channel corrupted with this probability, the paper's corruption rate (at least one per state)...
constexpr double kRepairFitRate = 0.3;

/// ...by U[-kRepairFitNoise, kRepairFitNoise] in normalised units (the paper's scale 1 on a unit
/// spread).
constexpr double kRepairFitNoise = 1.0;

// ---- the inverse-dynamics action check (action_check.h) ----

/// The fit needs at least this many training transitions per feature, and the calibration at
/// least kActionCheckMinCalibration held-out ones; with less the GCAN alone judges actions.
constexpr size_t kActionCheckSamplesPerFeature = 2;
constexpr size_t kActionCheckMinCalibration = 100;

/// Floor of the state and state-change standard deviations of the check's features (a constant
/// channel divides by this instead of zero).
constexpr float kActionCheckStdFloor = 1e-6f;

/// Ridge term of the least-squares fit, relative to the mean diagonal of the normal equations: keeps
/// them solvable when features are collinear (e.g. a constant channel's products). Not fitted.
constexpr double kActionCheckRidge = 1e-4;

/// The check's residuals |a^ - a| are taken as Laplace, |r| ~ Exp(b): Q50 - Q25 = b ln 2 - b ln(4/3)
/// = b ln(kLaplaceQuartileRatio), which gives b from the lower half.
constexpr double kLaplaceQuartileRatio = 1.5;

/// `low` of an action channel (repaired above it once the transition is flagged) is the
/// residual exceeded by this fraction of clean ones: -b ln(kActionCheckLowTail).
constexpr double kActionCheckLowTail = 0.05;

/// The networks of the kMlp check (action_check.h; their widths and steps are GcanConfig's):
/// Adam's learning rate, the minibatch, and how often the held-out negative log-likelihood picks
/// the checkpoint kept.
constexpr double kActionCheckLr = 1e-3;
constexpr int kActionCheckBatch = 256;
constexpr int kActionCheckValidateEvery = 500;

/// Range of the network's log b (in units of the action's spread): keeps exp(-log b) finite.
constexpr float kActionCheckLogScaleMin = -7.0f;
constexpr float kActionCheckLogScaleMax = 3.0f;

/// Held-out actions are corrupted by U[-1, 1] x their standard deviation to compare the check
/// with the GCAN (the paper's random action corruption at scale 1).
constexpr double kActionCheckNoise = 1.0;

// ---- diagnosis in a repaired context: the offline repair and the runtime ----

/// The thresholds were calibrated on states whose past is clean. A past that holds a repair (or
/// the corruption it repaired) predicts the state after it less well: with the shipped Hopper
/// bundle under the paper's random attack, 39 % of the clean states right after a corrupted one
/// were flagged against 0.6 % elsewhere. Such a state is judged with its element and channel
/// thresholds scaled by this factor (the runtime's default, RcfdRuntime::set_after_repair_factor,
/// and the GCAN-alone offline repair); chosen on `rcfd eval --obs-noise` runs (docs/rcfd.md).
constexpr float kAfterRepairThresholdFactor = 2.0f;

/// The smallest threshold factor RcfdRuntime::set_after_repair_factor accepts.
constexpr float kMinThresholdFactor = 1e-3f;

// ---- persistent offsets (RcfdRuntime::set_latch_offsets) ----

/// A "strong" flag, the candidate onset of an offset: a flagged channel whose score is over this
/// many times its threshold. A design choice, not fitted.
constexpr float kOnsetFactor = 3.0f;

/// An onset is localised (a sensor's offset, not a disturbance of the whole state) when at most
/// this many channels flag strongly.
constexpr int kMaxOnsetChannels = 2;

/// A latched offset has ended when the channel as received is within this fraction of the
/// offset of the prediction.
constexpr float kOffsetEndFraction = 0.5f;

}  // namespace rcfd
