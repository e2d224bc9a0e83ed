# Beyond the paper: what a control engineer would give each side, on the paper's trials
# (the same seed as paper.yaml, so the same faults and noise draws: common random numbers).
#  - MPC with and without the state estimator (estimator: kalman), the neural Q-network
#    controller (neural_rl), online RL and all_open, over sensor noise 0, 0.05 and 0.1,
#    and at process noise 0.05 (the authors' semantics);
#  - MPC and neural_rl with a late diagnosis (2, 5 and 10 steps after the leak) and with
#    a diagnoser that blames the leaking tank's neighbour (diagnosed_fault: -2).
# The limit no controller can beat (ros2 run c130_bringup best_achievable) is the floor
# of the report's figures.
trials: 30
seed: 2018
faults: [0, 1, 2, 3, 4, 5, 6]
fault_draw: random
conditions:
  # sensor noise 0
  - {controller: mpc, noise: 0}
  - {controller: mpc, noise: 0, estimator: kalman}
  - {controller: neural_rl, noise: 0}
  - {controller: online_rl, noise: 0}
  - {controller: all_open, noise: 0}
  # sensor noise 0.05
  - {controller: mpc, noise: 0.05}
  - {controller: mpc, noise: 0.05, estimator: kalman}
  - {controller: neural_rl, noise: 0.05}
  - {controller: online_rl, noise: 0.05}
  - {controller: all_open, noise: 0.05}
  # sensor noise 0.1
  - {controller: mpc, noise: 0.1}
  - {controller: mpc, noise: 0.1, estimator: kalman}
  - {controller: neural_rl, noise: 0.1}
  - {controller: online_rl, noise: 0.1}
  - {controller: all_open, noise: 0.1}
  # process noise 0.05
  - {controller: mpc, noise: 0.05, noise_mode: process}
  - {controller: mpc, noise: 0.05, noise_mode: process, estimator: kalman}
  - {controller: neural_rl, noise: 0.05, noise_mode: process}
  - {controller: online_rl, noise: 0.05, noise_mode: process}
  - {controller: all_open, noise: 0.05, noise_mode: process}
  # a late diagnosis (sigma = 0; delay 0 is the sweep's first row)
  - {controller: mpc, detection_delay: 2}
  - {controller: neural_rl, detection_delay: 2}
  - {controller: mpc, detection_delay: 5}
  - {controller: neural_rl, detection_delay: 5}
  - {controller: mpc, detection_delay: 10}
  - {controller: neural_rl, detection_delay: 10}
  # a wrong diagnosis: the neighbour of the leaking tank is blamed
  - {controller: mpc, diagnosed_fault: -2}
  - {controller: neural_rl, diagnosed_fault: -2}
