# I(c; n) of RCFD's causal and non-causal features on every robot's corrupted log, measured the
# paper's way (KDE on 100 state pairs, cross-validated bandwidths, 500 bootstrap resamples) with
# the KSG estimator beside it, after 10k steps.
#   rcfd sweep run sweeps/disentanglement.yaml; rcfd sweep report sweeps/disentanglement.yaml
name: disentanglement
results: docs/results/sweeps/disentanglement.jsonl
work: runs/sweeps/disentanglement
run: {eval_every: 0, eval_episodes: 10, analyze: {samples: 100, bootstrap: 500}}
slurm: {cpus: 1, time: "01:00:00"}
# The terms beyond the paper, on hopper: HSIC alone; HSIC with n held to a capacity of 4 nats;
# HSIC with VICReg's variance floor on c and n (so that independence cannot come from a feature
# collapsing to a constant)
variants:
  hsic100: {rcfd: {lambda_independence: 100}}
  capacity4_hsic10: {rcfd: {lambda_capacity: 1, n_capacity: 4, lambda_independence: 10}}
  capacity4_hsic100: {rcfd: {lambda_capacity: 1, n_capacity: 4, lambda_independence: 100}}
  capacity4_hsic1000: {rcfd: {lambda_capacity: 1, n_capacity: 4, lambda_independence: 1000}}
  capacity4_hsic300_256: {rcfd: {lambda_capacity: 1, n_capacity: 4, lambda_independence: 300, hsic_samples: 256}}
  variance10_hsic100: {rcfd: {lambda_variance: 10, lambda_independence: 100}}
  variance10_hsic1000: {rcfd: {lambda_variance: 10, lambda_independence: 1000}}
  variance30_hsic300: {rcfd: {lambda_variance: 30, lambda_independence: 300}}
  variance100_hsic1000: {rcfd: {lambda_variance: 100, lambda_independence: 1000}}
  variance300_hsic3000: {rcfd: {lambda_variance: 300, lambda_independence: 3000}}
  variance1000_hsic10000: {rcfd: {lambda_variance: 1000, lambda_independence: 10000}}
  # CausalVAE's own parts (Yang et al., 2021) in their label-free form: the mask layer, and the
  # conditional prior of the next state's factors given (phi(s), a), alone and together
  mask1: {rcfd: {lambda_mask: 1}}
  prior1: {rcfd: {lambda_conditional_prior: 1}}
  mask1_prior1: {rcfd: {lambda_mask: 1, lambda_conditional_prior: 1}}
  # the KL at full weight (beta 1), where what the prior saves counts ten times more, with and
  # without the conditional prior
  kl1: {rcfd: {kl_weight: 1}}
  prior1_kl1: {rcfd: {lambda_conditional_prior: 1, kl_weight: 1}}
  # the conditional prior with VICReg's variance floor, which keeps n from shrinking
  prior1_variance100: {rcfd: {lambda_conditional_prior: 1, lambda_variance: 100}}
  # and with HSIC at ten times the floor, the strongest pair above
  prior1_variance300_hsic3000: {rcfd: {lambda_conditional_prior: 1, lambda_variance: 300, lambda_independence: 3000}}
axes:
  robot: [hopper, walker2d, halfcheetah]
  element: obs
  algo: rcfd
  steps: 10000
  seed: 0
grids:
  - {variant: default}
  - {robot: hopper, variant: [hsic100, capacity4_hsic10, capacity4_hsic100, capacity4_hsic1000, capacity4_hsic300_256,
                   variance10_hsic100, variance10_hsic1000, variance30_hsic300, variance100_hsic1000,
                   variance300_hsic3000]}
  - {robot: [walker2d, halfcheetah], variant: [variance100_hsic1000, variance300_hsic3000]}
  # seeds 1 and 2 of the default and of the floor at 300 with HSIC at 3000 on every robot, and a
  # tenfold stronger pair where walker2d and halfcheetah stayed above 0.23
  - {robot: [walker2d, halfcheetah], variant: variance1000_hsic10000}
  - {seed: [1, 2], variant: [default, variance300_hsic3000]}
  - {variant: [mask1, prior1, mask1_prior1]}
  - {robot: hopper, variant: [kl1, prior1_kl1]}
  - {variant: [prior1_variance100, prior1_variance300_hsic3000]}
  # seeds 1 and 2 of the conditional prior where it moved the state into c, and of the prior
  # with the floor and HSIC where it gave the lowest estimate
  - {robot: [walker2d, halfcheetah], variant: prior1, seed: [1, 2]}
  - {robot: hopper, variant: prior1_variance300_hsic3000, seed: [1, 2]}
report:
  out: docs/results/sweeps
  title: "Disentanglement: I(c; n) on every robot"
  description: >-
    RCFD with its default configuration, trained 10,000 steps on each robot's medium-replay log
    with 30 % of the observations corrupted at random (scale 1.0, RIQL's protocol), then
    `rcfd analyze` on the same log. The paper reports 0.23 nats [0.19, 0.28].
  tables:
    - {title: "I(c; n), KDE (nats)", rows: [robot, variant], metric: analysis.mutual_information.nats, digits: 3}
    - {title: "KDE 95 % CI, low", rows: [robot, variant], metric: analysis.mutual_information.ci95.0, digits: 3}
    - {title: "KDE 95 % CI, high", rows: [robot, variant], metric: analysis.mutual_information.ci95.1, digits: 3}
    - {title: "I(c; n), KSG k = 3 on 100 pairs", rows: [robot, variant], metric: analysis.mutual_information.ksg.nats, digits: 3}
    - {title: "I(c; n), KSG k = 3 on 1,000 pairs", rows: [robot, variant], metric: analysis.mutual_information.ksg_large.nats,
       digits: 3}
    - {title: "Normalised score", rows: [robot, variant], metric: final_normalized}
    - {title: "Spread of c (mean std of its components)", rows: [robot, variant], metric: analysis.feature_spread.c_mean,
       digits: 3}
    - {title: "Spread of n (mean std of its components; near 0: n collapsed)", rows: [robot, variant],
       metric: analysis.feature_spread.n_mean, digits: 3}
    - {title: "Decoder sensitivity to n (0: the decoder ignores n)", rows: [robot, variant],
       metric: analysis.decoder_sensitivity_to_n, digits: 3}
