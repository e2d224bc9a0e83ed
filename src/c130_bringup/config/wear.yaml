# Wear (model.md, "Wear: faults that grow, and what is left"; issue 31, item 7): the paper's
# conclusion prefers RL "in situations when the system degrades over time". Asked here:
#  - the same faults abrupt and growing: a leak (the paper's F = 8) in T1, T2 and TLA, a
#    pump that fails (pump_degraded c=0: abrupt it is pump_failure, bit for bit) in T1, T2
#    and TLA, and a valve degrading to k = 0.25 (V1), each at ramps 0 (abrupt), 5, 10 and
#    20 (one tank of each mirrored pair: T4, T3 and TRA behave as T1, T2 and TLA, so they
#    would count one fault twice);
#  - MPC + estimator, online RL and neural_rl, at sensor noise 0, 0.02 and 0.05, told the
#    faults by the oracle and by our diagnoser, with our prognoser predicting throughout;
#  - faults in order, one trial of each (sequential draw: trial k of every condition has
#    the same scenario and plant seed, so MPC and RL pair trial by trial, and trial k of
#    one ramp pairs with the same fault abrupt by its place in the list).
# neural_rl was trained on every fault class, abrupt and growing (ramps 5, 10 and 20),
# conditioned on the diagnosis it is told: it acts on every scenario here (docs/beyond.md,
# "neural_rl"). make demo runs this campaign in-process.
trials: 28
seed: 2018
fault_draw: sequential
faults:
  - leak T1
  - leak T2
  - leak TLA
  - pump_degraded T1 c=0
  - pump_degraded T2 c=0
  - pump_degraded TLA c=0
  - valve_degraded V1 k=0.25
  - leak T1 ramp=5
  - leak T2 ramp=5
  - leak TLA ramp=5
  - pump_degraded T1 c=0 ramp=5
  - pump_degraded T2 c=0 ramp=5
  - pump_degraded TLA c=0 ramp=5
  - valve_degraded V1 k=0.25 ramp=5
  - leak T1 ramp=10
  - leak T2 ramp=10
  - leak TLA ramp=10
  - pump_degraded T1 c=0 ramp=10
  - pump_degraded T2 c=0 ramp=10
  - pump_degraded TLA c=0 ramp=10
  - valve_degraded V1 k=0.25 ramp=10
  - leak T1 ramp=20
  - leak T2 ramp=20
  - leak TLA ramp=20
  - pump_degraded T1 c=0 ramp=20
  - pump_degraded T2 c=0 ramp=20
  - pump_degraded TLA c=0 ramp=20
  - valve_degraded V1 k=0.25 ramp=20
conditions:
  - {controller: mpc, estimator: kalman, noise: 0, prognoser: ours}
  - {controller: online_rl, noise: 0, prognoser: ours}
  - {controller: neural_rl, noise: 0, prognoser: ours}
  - {controller: mpc, estimator: kalman, noise: 0.02, prognoser: ours}
  - {controller: online_rl, noise: 0.02, prognoser: ours}
  - {controller: neural_rl, noise: 0.02, prognoser: ours}
  - {controller: mpc, estimator: kalman, noise: 0.05, prognoser: ours}
  - {controller: online_rl, noise: 0.05, prognoser: ours}
  - {controller: neural_rl, noise: 0.05, prognoser: ours}
  - {controller: mpc, estimator: kalman, noise: 0, diagnosis: diagnoser, prognoser: ours}
  - {controller: online_rl, noise: 0, diagnosis: diagnoser, prognoser: ours}
  - {controller: neural_rl, noise: 0, diagnosis: diagnoser, prognoser: ours}
  - {controller: mpc, estimator: kalman, noise: 0.02, diagnosis: diagnoser, prognoser: ours}
  - {controller: online_rl, noise: 0.02, diagnosis: diagnoser, prognoser: ours}
  - {controller: neural_rl, noise: 0.02, diagnosis: diagnoser, prognoser: ours}
  - {controller: mpc, estimator: kalman, noise: 0.05, diagnosis: diagnoser, prognoser: ours}
  - {controller: online_rl, noise: 0.05, diagnosis: diagnoser, prognoser: ours}
  - {controller: neural_rl, noise: 0.05, diagnosis: diagnoser, prognoser: ours}
