# Parameters of `ros2 run c130_ftc_controllers mpc --ros-args --params-file <this file>`.
# Defaults: the paper's Table 1. Read again at every trial start.
mpc:
  ros__parameters:
    seed: 0                   # controller seed; each trial reseeds with (seed, the plant's trial seed)
    dt: 1.0                   # the model's substep in seconds (as the plant's dt)
    control_period: 0.0       # seconds between decisions, a multiple of dt, as the plant's (0: dt)
    evaluation_budget: 0      # the most model evaluations one decision may spend (0: none)
    noise_sigma: 0.0          # process noise the look-ahead applies (noise_mode process only; the authors' implementation)
    noise_mode: sensor        # sensor: noise-free look-ahead; process: noisy look-ahead
    measurement_topic: /fuel/levels  # or /fuel/estimated_levels (the estimator node); read at start-up
    horizon: 1                # N: control periods the search looks ahead (the least, with a budget)
    density: 1.0              # rho: fraction of the 64 actions advanced per expansion
    mpc_cost: lowest          # lowest: the lowest imbalance anywhere (the paper's); path: each path's worst, its best path
    diagnosis_wait: false     # act on the diagnoser's verdict on this step's measurement, waiting for it (false: on the one on the step before)
