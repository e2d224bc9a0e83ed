# A campaign small enough for the tests: every controller, a noisy condition in each noise
# semantics, two trials each, faults drawn in order.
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
