# A campaign small enough for the tests: every controller, a noisy condition in each noise
# semantics, a two-point noise sweep (all_open) and density sweep (MPC), a half-second
# step (dt for the plant and the controller alike), a late and wrong diagnosis, MPC on the
# estimator's estimates at sensor noise 0.1, the trained neural_rl at 0.05; two trials each,
# faults in order.
trials: 2
seed: 3
faults: [1, 2, 3, 4, 5, 6]
fault_draw: sequential
conditions:
  - {controller: none}
  - {controller: all_open}
  - {controller: random}
  - {controller: mpc, noise: 0.05, noise_mode: sensor, density: 0.5}
  - {controller: offline_rl, noise: 0.05, noise_mode: process}
  - {controller: online_rl, noise: 0.0, density: 0.5, epsilon: 0.2}
  - {controller: all_open, noise: 0.05}
  - {controller: mpc}
  - {controller: mpc, density: 0.5}
  - {controller: mpc, noise: 0.02, dt: 0.5}
  - {controller: mpc, detection_delay: 3, diagnosed_fault: 2}
  - {controller: mpc, noise: 0.1, estimator: kalman}
  - {controller: neural_rl, noise: 0.05}
