# Parameters of `ros2 run c130_fuel_sim fault_injector --ros-args --params-file <this file>`.
# Setting any of them at run time announces a new scenario (for the plant's next trial).
fault_injector:
  ros__parameters:
    draw: fixed             # fixed | random | sequential (faults in order, cycling)
    fault: 0                # draw=fixed: 0 none, 1..6 = T1 T2 TLA TRA T3 T4
    faults: [0, 1, 2, 3, 4, 5, 6]   # draw=random or sequential: the faults drawn
    seed: 0                 # seed of the random draws
    leak_constant: 8.0      # F: the leaking tank loses 1/F of its fuel per second
    onset_step: 0           # trial step the leak starts at
    detection_delay: 0      # steps from onset to diagnosis (the paper: 0)
