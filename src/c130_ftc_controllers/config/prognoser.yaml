# Parameters of `ros2 run c130_ftc_controllers prognoser --ros-args --params-file <this file>`.
# A prognoser (docs/nodes.md): it predicts under a twin of the running controller, so it is
# told that controller and its parameters; the plant's time comes from each trial's start
# event, and the twin is built again at every trial start.
prognoser:
  ros__parameters:
    controller: mpc                 # the controller running in the loop
    controller_parameters: "{}"     # its parameters as its node has them, e.g. "{seed: 0, horizon: 2}"
    measurement_topic: /fuel/levels # what it is shown: or /fuel/estimated_levels
    noise_sigma: 0.0                # the plant's noise the ensemble assumes
    noise_mode: sensor              # or process
    members: 8                      # ensemble members when there is noise
    seed: 0                         # seed of its draws
    diagnosis_wait: false     # act on the diagnoser's verdict on this step's measurement, waiting for it (false: on the one on the step before)
