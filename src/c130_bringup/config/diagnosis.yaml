# A diagnoser in the loop: the controllers told what a model-based diagnoser finds in the
# data (diagnosis: diagnoser), against the oracle (the fault injector tells the truth) and
# no diagnosis at all (diagnosis: none), on the same trials (common random numbers).
#  - leaks in every tank, later onsets, another leak size; pump failures; a stuck and a
#    biased sensor, one beside a leak; valves stuck or degraded beside a leak; and
#    fault-free trials (five in every 22: ten per condition, thirty per noise level over
#    the three controllers, for the false-alarm rate);
#  - MPC + estimator, neural_rl and online RL at sensor noise 0, 0.02 and 0.05 (neural_rl
#    was trained on every fault class and acts on every scenario here, as it is told it).
# The report's section "Diagnosis" has the detection, isolation and false-alarm figures,
# the confusion matrix, the threshold's trade-off and the isolability table.
trials: 44
seed: 2018
fault_draw: sequential
faults:
  - none
  - leak T1
  - leak T2
  - none
  - leak TLA
  - leak TRA
  - none
  - leak T3
  - leak T4
  - leak T2 onset=5
  - leak T3 F=4 onset=8
  - none
  - pump_failure T1
  - pump_failure T2
  - pump_failure T4 onset=3
  - none
  - sensor_stuck T1
  - sensor_bias T3 onset=4
  - leak T1 + sensor_stuck T4
  - leak T1 + valve_stuck_closed V1
  - leak T4 + valve_degraded V4
  - leak T2 + valve_stuck_open V3
conditions:
  - {controller: mpc, noise: 0, estimator: kalman, diagnosis: diagnoser}
  - {controller: mpc, noise: 0, estimator: kalman, diagnosis: oracle}
  - {controller: mpc, noise: 0, estimator: kalman, diagnosis: none}
  - {controller: neural_rl, noise: 0, diagnosis: diagnoser}
  - {controller: neural_rl, noise: 0, diagnosis: oracle}
  - {controller: neural_rl, noise: 0, diagnosis: none}
  - {controller: online_rl, noise: 0, diagnosis: diagnoser}
  - {controller: online_rl, noise: 0, diagnosis: oracle}
  - {controller: online_rl, noise: 0, diagnosis: none}
  - {controller: mpc, noise: 0.02, estimator: kalman, diagnosis: diagnoser}
  - {controller: mpc, noise: 0.02, estimator: kalman, diagnosis: oracle}
  - {controller: mpc, noise: 0.02, estimator: kalman, diagnosis: none}
  - {controller: neural_rl, noise: 0.02, diagnosis: diagnoser}
  - {controller: neural_rl, noise: 0.02, diagnosis: oracle}
  - {controller: neural_rl, noise: 0.02, diagnosis: none}
  - {controller: online_rl, noise: 0.02, diagnosis: diagnoser}
  - {controller: online_rl, noise: 0.02, diagnosis: oracle}
  - {controller: online_rl, noise: 0.02, diagnosis: none}
  - {controller: mpc, noise: 0.05, estimator: kalman, diagnosis: diagnoser}
  - {controller: mpc, noise: 0.05, estimator: kalman, diagnosis: oracle}
  - {controller: mpc, noise: 0.05, estimator: kalman, diagnosis: none}
  - {controller: neural_rl, noise: 0.05, diagnosis: diagnoser}
  - {controller: neural_rl, noise: 0.05, diagnosis: oracle}
  - {controller: neural_rl, noise: 0.05, diagnosis: none}
  - {controller: online_rl, noise: 0.05, diagnosis: diagnoser}
  - {controller: online_rl, noise: 0.05, diagnosis: oracle}
  - {controller: online_rl, noise: 0.05, diagnosis: none}
