# Time and compute (model.md, "Time"; docs/time.md): the paper's question asked again when a
# decision takes time and the plant runs between decisions.
#  - the plant in substeps of 0.25 s throughout, so that every period below is a whole
#    number of substeps and the limit at each period is the floor of its row;
#  - MPC (N = 1, 2, 3), online RL, offline RL, neural_rl and all_open, told the truth at
#    sensor noise 0, on four leaks and four pump failures in order (one trial of each);
#  - swept one knob at a time: the control period (0.25 to 4), the command delay (0 to 1
#    at a period of 1), the evaluation budget (64 to 4,096 model evaluations a decision)
#    and the compute scale (0 to 1,000: a command waits that many times its decision's
#    wall time, so that row measures this machine's compute, not only the controller's).
# neural_rl was trained on every fault class at the paper's period: it acts on the pump
# failures too, at another period with inputs it was not trained on (docs/beyond.md).
# make demo runs this campaign in-process.
trials: 8
seed: 2018
fault_draw: sequential
faults: [leak T1, leak T2, leak TLA, leak T4, pump_failure T1, pump_failure T2,
         pump_failure TLA, pump_failure T4]
conditions:
  # the control period (plant_dt 0.25 throughout: 1, 2, 4, 8 and 16 substeps a period)
  - {controller: mpc, plant_dt: 0.25, control_period: 0.25}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 0.25}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 0.25}
  - {controller: online_rl, plant_dt: 0.25, control_period: 0.25}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 0.25}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 0.25}
  - {controller: all_open, plant_dt: 0.25, control_period: 0.25}
  - {controller: mpc, plant_dt: 0.25, control_period: 0.5}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 0.5}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 0.5}
  - {controller: online_rl, plant_dt: 0.25, control_period: 0.5}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 0.5}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 0.5}
  - {controller: all_open, plant_dt: 0.25, control_period: 0.5}
  - {controller: mpc, plant_dt: 0.25, control_period: 1}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 1}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 1}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 1}
  - {controller: all_open, plant_dt: 0.25, control_period: 1}
  - {controller: mpc, plant_dt: 0.25, control_period: 2}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 2}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 2}
  - {controller: online_rl, plant_dt: 0.25, control_period: 2}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 2}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 2}
  - {controller: all_open, plant_dt: 0.25, control_period: 2}
  - {controller: mpc, plant_dt: 0.25, control_period: 4}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 4}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 4}
  - {controller: online_rl, plant_dt: 0.25, control_period: 4}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 4}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 4}
  - {controller: all_open, plant_dt: 0.25, control_period: 4}
  # the command delay at a period of 1 (delay 0 is the period sweep's row)
  - {controller: mpc, plant_dt: 0.25, control_period: 1, command_delay: 0.25}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 1, command_delay: 0.25}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 1, command_delay: 0.25}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, command_delay: 0.25}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, command_delay: 0.25}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 1, command_delay: 0.25}
  - {controller: mpc, plant_dt: 0.25, control_period: 1, command_delay: 0.5}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 1, command_delay: 0.5}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 1, command_delay: 0.5}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, command_delay: 0.5}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, command_delay: 0.5}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 1, command_delay: 0.5}
  - {controller: mpc, plant_dt: 0.25, control_period: 1, command_delay: 1}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 1, command_delay: 1}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 1, command_delay: 1}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, command_delay: 1}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, command_delay: 1}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 1, command_delay: 1}
  # the evaluation budget at a period of 1: anytime MPC at density 0.25 (16 states a
  # level: deeper as the budget grows), online RL (its least: 67) and offline RL
  - {controller: mpc, plant_dt: 0.25, density: 0.25, control_period: 1, evaluation_budget: 64}
  - {controller: mpc, plant_dt: 0.25, density: 0.25, control_period: 1, evaluation_budget: 256}
  - {controller: mpc, plant_dt: 0.25, density: 0.25, control_period: 1, evaluation_budget: 1024}
  - {controller: mpc, plant_dt: 0.25, density: 0.25, control_period: 1, evaluation_budget: 4096}
  - {controller: mpc, plant_dt: 0.25, density: 0.25, control_period: 1}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, evaluation_budget: 256}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, evaluation_budget: 1024}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, evaluation_budget: 4096}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, evaluation_budget: 64}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, evaluation_budget: 256}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, evaluation_budget: 1024}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, evaluation_budget: 4096}
  # compute charged at a period of 1: a command waits compute_scale times its decision's
  # wall time (0 is the period sweep's row)
  - {controller: mpc, plant_dt: 0.25, control_period: 1, compute_scale: 10}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 1, compute_scale: 10}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 1, compute_scale: 10}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, compute_scale: 10}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, compute_scale: 10}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 1, compute_scale: 10}
  - {controller: mpc, plant_dt: 0.25, control_period: 1, compute_scale: 100}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 1, compute_scale: 100}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 1, compute_scale: 100}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, compute_scale: 100}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, compute_scale: 100}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 1, compute_scale: 100}
  - {controller: mpc, plant_dt: 0.25, control_period: 1, compute_scale: 1000}
  - {controller: mpc, plant_dt: 0.25, horizon: 2, control_period: 1, compute_scale: 1000}
  - {controller: mpc, plant_dt: 0.25, horizon: 3, control_period: 1, compute_scale: 1000}
  - {controller: online_rl, plant_dt: 0.25, control_period: 1, compute_scale: 1000}
  - {controller: offline_rl, plant_dt: 0.25, control_period: 1, compute_scale: 1000}
  - {controller: neural_rl, plant_dt: 0.25, control_period: 1, compute_scale: 1000}
