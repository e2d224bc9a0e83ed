# Parameters of `ros2 run c130_ftc_controllers diagnoser --ros-args --params-file <this file>`.
# A model-based diagnoser (docs/diagnoser.md); dt comes from each trial's
# start event, and the parameters are read again at every trial start.
diagnoser:
  ros__parameters:
    threshold: 12.0           # nats of log-likelihood ratio before a fault is announced (later, fewer false alarms)
    sensor_noise_sigma: 0.0   # sigma of the multiplicative sensor gain N(1, sigma) it assumes
    model_error_std: 0.05     # per-step std of what the model does not know, level units
    growing_faults: true      # also try faults that grow, at a grid of growth rates
    measurement_topic: /fuel/levels   # or /fuel/estimated_levels
