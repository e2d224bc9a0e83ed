rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 7898933
  starting_time:
    nanoseconds_since_epoch: 1797388898752689938
  message_count: 389
  topics_with_message_count:
  - topic_metadata:
      name: /fuel/leak
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 2
  - topic_metadata:
      name: /fuel/diagnosis
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 2
  - topic_metadata:
      name: /trial/events
      type: diagnostic_msgs/msg/DiagnosticArray
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 4
  - topic_metadata:
      name: /fuel/levels
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 55
  - topic_metadata:
      name: /clock
      type: rosgraph_msgs/msg/Clock
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 55
  - topic_metadata:
      name: /fuel/true_levels
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 55
  - topic_metadata:
      name: /fuel/valves
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 55
  - topic_metadata:
      name: /fuel/imbalance
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 55
  - topic_metadata:
      name: /fuel/valve_cmd
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 53
  - topic_metadata:
      name: /controller/decisions
      type: sensor_msgs/msg/JointState
      serialization_format: cdr
      offered_qos_profiles:
      - history: keep_last
        depth: 1000
        reliability: reliable
        durability: transient_local
        deadline:
          sec: 9223372036
          nsec: 854775807
        lifespan:
          sec: 9223372036
          nsec: 854775807
        liveliness: automatic
        liveliness_lease_duration:
          sec: 9223372036
          nsec: 854775807
        avoid_ros_namespace_conventions: false
      type_description_hash: ''
    message_count: 53
  compression_format: ''
  compression_mode: ''
  relative_file_paths:
  - bag_0.mcap
  files:
  - path: bag_0.mcap
    starting_time:
      nanoseconds_since_epoch: 1797388898752689938
    duration:
      nanoseconds: 7898933
    message_count: 389
  custom_data:
    condition: 10_mpc_sigma0_sensor_rho1_delay3_diagnosed2
    controller: mpc
    noise: '0.0'
    noise_mode: sensor
    density: '1.0'
    dt: '1.0'
    epsilon: ''
    horizon: '1'
    command: ''
    detection_delay: '3'
    diagnosed_fault: '2'
    estimator: none
    identity_digest: 641a2105d45bc789a7e78d03f7d35ecc374a9c9d5eaf722d593eea4505e5c9a5
    identity: '{"condition": "10_mpc_sigma0_sensor_rho1_delay3_diagnosed2", "controller":
      "mpc", "fault_draw": "sequential", "faults": [1, 2, 3, 4, 5, 6], "nodes": {"fault_injector":
      {"detection_delay": 3, "diagnosed_fault": 2, "draw": "sequential", "fault":
      0, "faults": [1, 2, 3, 4, 5, 6], "leak_constant": 8.0, "onset_step": 0, "seed":
      3}, "mpc": {"density": 1.0, "dt": 1.0, "horizon": 1, "measurement_topic": "/fuel/levels",
      "noise_mode": "sensor", "noise_sigma": 0.0, "seed": 3}, "plant": {"autostart":
      false, "command_timeout": 10.0, "dt": 1.0, "mode": "lockstep", "noise_mode":
      "sensor", "noise_sigma": 0.0, "rate": 10.0, "run": "10_mpc_sigma0_sensor_rho1_delay3_diagnosed2",
      "seed": 3}}, "seed": 3, "transport": "in-process", "trials": 2, "version": {"git":
      "e9504d978ffc57025080ac336fa9711af0f7763e", "numba": "0.68.1", "numpy": "2.4.6",
      "packages": {"c130_bringup": "0.1.0", "c130_ftc_controllers": "0.1.0", "c130_fuel_sim":
      "0.1.0"}, "python": "3.11.7", "source_sha256": "ac705e2ab8f8686d66121c29cf9aecfe6ab03c96ac58c2a54345da563cdf5b71"}}'
  ros_distro: jazzy
