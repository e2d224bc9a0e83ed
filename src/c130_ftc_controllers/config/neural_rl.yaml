# Parameters of `ros2 run c130_ftc_controllers neural_rl --ros-args --params-file <this file>`.
# The network is trained ahead (`ros2 run c130_ftc_controllers train_neural_rl`, defaults:
# Table 1's discount gamma = 0.75, docs/beyond.md, "neural_rl"). Read again at every trial start.
neural_rl:
  ros__parameters:
    seed: 0                   # controller seed; each trial reseeds with (seed, the plant's trial seed)
    dt: 1.0                   # the model's substep in seconds (as the plant's dt)
    control_period: 0.0       # seconds between decisions, a multiple of dt, as the plant's (0: dt)
    evaluation_budget: 0      # the most model evaluations one decision may spend (0: none)
    noise_sigma: 0.0          # the sensor noise it is told (a feature of its network); process noise of the look-ahead in process mode
    noise_mode: sensor        # sensor: noise-free look-ahead; process: noisy look-ahead
    measurement_topic: /fuel/levels  # or /fuel/estimated_levels (the estimator node); read at start-up
    weights: ''               # the trained Q-network (.npz from train_neural_rl); '' for the packaged one
    diagnosis_wait: false     # act on the diagnoser's verdict on this step's measurement, waiting for it (false: on the one on the step before)
