# Parameters of `ros2 run c130_ftc_controllers estimator --ros-args --params-file <this file>`.
# An extended Kalman filter on the plant's model (docs/beyond.md, "The estimator"); dt comes
# from each trial's start event. Read again at every trial start.
estimator:
  ros__parameters:
    sensor_noise_sigma: 0.0   # sigma of the multiplicative sensor gain N(1, sigma) the filter assumes
    process_noise_sigma: 0.0  # sigma of the multiplicative process noise after each step
    model_error_std: 0.05     # per-step std of what the model does not know (an undiagnosed leak), level units
    initial_std: 0.0          # std of the initial load about full tanks (0: the fuel load is known)
    outlier_gate: 5.0         # a reading this many std from the prediction: the model failed for that tank (0: never)
    diagnosis_wait: false     # act on the diagnoser's verdict on this step's measurement, waiting for it (false: on the one on the step before)
