# Parameters of `ros2 run c130_fuel_sim plant --ros-args --params-file <this file>`.
# Every value is read again at each reset: a change takes effect from the next trial.
plant:
  ros__parameters:
    mode: lockstep          # lockstep | realtime
    dt: 1.0                 # simulated seconds per step (model.md: dt = 1)
    command_timeout: 2.0    # lockstep: wall seconds before a missed deadline holds the valves
    rate: 10.0              # realtime: steps per wall-clock second
    noise_sigma: 0.0        # multiplicative Gaussian gain g ~ N(1, sigma)
    noise_mode: sensor      # sensor (the paper's text) | process (the authors' code)
    seed: 0                 # noise seed of the first trial; then seed+1, seed+2, ...
    autostart: true         # start the first trial when the first leak scenario arrives
