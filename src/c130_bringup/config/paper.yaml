# The paper's experiments (Ahmed, Khorasgani and Biswas 2018), 30 trials per condition,
# faults 0-6 drawn at random per trial (the authors' implementation drew from 0-6).
# Every condition sees the same seeds: the same fault sequence and plant noise draws.
trials: 30
seed: 2018
faults: [0, 1, 2, 3, 4, 5, 6]
fault_draw: random
conditions:
  # Figure 1, the noise sweep: rho = 1 for MPC and offline RL, Table 1 otherwise.
  # (The paper's text: sensor noise.)
  - {controller: none, noise: 0, noise_mode: sensor}
  - {controller: all_open, noise: 0, noise_mode: sensor}
  - {controller: mpc, noise: 0, noise_mode: sensor, density: 1.0}
  - {controller: offline_rl, noise: 0, noise_mode: sensor}
  - {controller: online_rl, noise: 0, noise_mode: sensor}
  - {controller: none, noise: 0.01, noise_mode: sensor}
  - {controller: all_open, noise: 0.01, noise_mode: sensor}
  - {controller: mpc, noise: 0.01, noise_mode: sensor, density: 1.0}
  - {controller: offline_rl, noise: 0.01, noise_mode: sensor}
  - {controller: online_rl, noise: 0.01, noise_mode: sensor}
  - {controller: none, noise: 0.02, noise_mode: sensor}
  - {controller: all_open, noise: 0.02, noise_mode: sensor}
  - {controller: mpc, noise: 0.02, noise_mode: sensor, density: 1.0}
  - {controller: offline_rl, noise: 0.02, noise_mode: sensor}
  - {controller: online_rl, noise: 0.02, noise_mode: sensor}
  - {controller: none, noise: 0.05, noise_mode: sensor}
  - {controller: all_open, noise: 0.05, noise_mode: sensor}
  - {controller: mpc, noise: 0.05, noise_mode: sensor, density: 1.0}
  - {controller: offline_rl, noise: 0.05, noise_mode: sensor}
  - {controller: online_rl, noise: 0.05, noise_mode: sensor}
  - {controller: none, noise: 0.1, noise_mode: sensor}
  - {controller: all_open, noise: 0.1, noise_mode: sensor}
  - {controller: mpc, noise: 0.1, noise_mode: sensor, density: 1.0}
  - {controller: offline_rl, noise: 0.1, noise_mode: sensor}
  - {controller: online_rl, noise: 0.1, noise_mode: sensor}
  # Figure 2, the density sweep: MPC and online RL with epsilon = 0.2, sigma = 0.
  - {controller: mpc, noise: 0.0, density: 1.0}
  - {controller: online_rl, noise: 0.0, density: 1.0, epsilon: 0.2}
  - {controller: mpc, noise: 0.0, density: 0.8}
  - {controller: online_rl, noise: 0.0, density: 0.8, epsilon: 0.2}
  - {controller: mpc, noise: 0.0, density: 0.6}
  - {controller: online_rl, noise: 0.0, density: 0.6, epsilon: 0.2}
  - {controller: mpc, noise: 0.0, density: 0.4}
  - {controller: online_rl, noise: 0.0, density: 0.4, epsilon: 0.2}
  - {controller: mpc, noise: 0.0, density: 0.2}
  - {controller: online_rl, noise: 0.0, density: 0.2, epsilon: 0.2}
  # Table 3, the combined case (sigma = 0.05, rho = 0.5), in both noise semantics:
  # sensor (the paper's text) and process (the authors' implementation).
  - {controller: mpc, noise: 0.05, noise_mode: sensor, density: 0.5}
  - {controller: online_rl, noise: 0.05, noise_mode: sensor, density: 0.5}
  - {controller: all_open, noise: 0.05, noise_mode: sensor}
  - {controller: mpc, noise: 0.05, noise_mode: process, density: 0.5}
  - {controller: online_rl, noise: 0.05, noise_mode: process, density: 0.5}
  - {controller: all_open, noise: 0.05, noise_mode: process}
