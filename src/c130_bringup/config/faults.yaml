# Faults beyond leaks (model.md, "Faults beyond leaks"): every kind the paper names as what
# limits a fault-tolerant controller, against the controllers of the beyond campaign.
#  - leaks of other magnitudes (F = 4 and 16 beside the paper's 8), pump failures, a valve
#    stuck closed, stuck open or degraded beside a leak, biased and stuck sensors alone and
#    beside a leak; the scenario without the sensor fault is in the list too, so each sensor
#    fault's cost reads against its twin;
#  - MPC (N = 1 and 2), MPC + estimator, online RL, neural_rl (trained on every class, so
#    it acts on each; the report says where it beats MPC) and all_open, at sensor noise
#    0 and 0.05, told the truth and (but all_open, which is told nothing) the nominal
#    diagnosis: the true faults with their default magnitudes, a model that is wrong about
#    how fast a tank leaks;
#  - faults in order, three trials of each (sequential draw: every condition sees the same
#    scenario and seed at each trial number).
# The limit (ros2 run c130_bringup best_achievable --faults ...) is the floor of each row.
trials: 39
seed: 2018
fault_draw: sequential
faults:
  - none
  - leak T1
  - leak T1 F=4
  - leak T1 F=16
  - pump_failure T1
  - pump_failure T2
  - leak T1 + valve_stuck_closed V1
  - leak T1 + valve_stuck_open V4
  - leak T1 + valve_degraded V1
  - sensor_bias T1
  - sensor_stuck T1
  - leak T1 + sensor_bias T4
  - leak T1 + sensor_stuck T4
conditions:
  # sensor noise 0, the true diagnosis
  - {controller: mpc, noise: 0}
  - {controller: mpc, noise: 0, horizon: 2}
  - {controller: mpc, noise: 0, estimator: kalman}
  - {controller: online_rl, noise: 0}
  - {controller: neural_rl, noise: 0}
  - {controller: all_open, noise: 0}
  # sensor noise 0.05, the true diagnosis
  - {controller: mpc, noise: 0.05}
  - {controller: mpc, noise: 0.05, horizon: 2}
  - {controller: mpc, noise: 0.05, estimator: kalman}
  - {controller: online_rl, noise: 0.05}
  - {controller: neural_rl, noise: 0.05}
  - {controller: all_open, noise: 0.05}
  # the nominal diagnosis: the right faults, the default magnitudes
  - {controller: mpc, noise: 0, diagnosed_fault: nominal}
  - {controller: mpc, noise: 0, horizon: 2, diagnosed_fault: nominal}
  - {controller: mpc, noise: 0, estimator: kalman, diagnosed_fault: nominal}
  - {controller: online_rl, noise: 0, diagnosed_fault: nominal}
  - {controller: neural_rl, noise: 0, diagnosed_fault: nominal}
  - {controller: mpc, noise: 0.05, diagnosed_fault: nominal}
  - {controller: mpc, noise: 0.05, horizon: 2, diagnosed_fault: nominal}
  - {controller: mpc, noise: 0.05, estimator: kalman, diagnosed_fault: nominal}
  - {controller: online_rl, noise: 0.05, diagnosed_fault: nominal}
  - {controller: neural_rl, noise: 0.05, diagnosed_fault: nominal}
