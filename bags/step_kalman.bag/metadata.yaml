rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    twomass.run_info: '{"controller": {"T1": 0.203, "T2": 0.203, "Tc": 0.0026, "Ts":
      0.001, "Tt": 0.0, "me_max": 3.0, "w0": 40.0, "xi": 0.7}, "estimators": ["kalman"],
      "feedback": "true", "gains": {"KI": 274.28710400000006, "KP": 19.200097280000005,
      "k1": 0.49966079999999957, "k2": 0.18416066691928767}, "models": {}, "plant":
      {"T1": 0.203, "T2": 0.203, "Tc": 0.0026, "Tm": 0.0005, "Ts": 0.001, "eps": 0.02,
      "me_max": 3.0, "me_noise": 0.0, "mf1_c": 0.02, "mf1_v": 0.01, "mf2_c": 0.02,
      "mf2_v": 0.01, "ppr": 0, "seed": 0, "substeps": 10, "w_N": 151.84364492350667,
      "w_stick": 0.002}, "preset": "clean", "samples": 1000, "scenario": {"controller":
      {}, "duration": 1.0, "load": "active", "mL": {"interp": "step", "points": [[0.0,
      0.0]]}, "name": "step", "seed": 0, "w_ref": {"interp": "step", "points": [[0.0,
      0.0], [0.1, 0.1]]}}, "seed": 0, "source": "simulate"}'
  duration:
    nanoseconds: 999000000
  files:
  - duration:
      nanoseconds: 999000000
    message_count: 5001
    path: step_kalman.bag.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 5001
  relative_file_paths:
  - step_kalman.bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: /twomass/run_info
      offered_qos_profiles: []
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  - message_count: 1000
    topic_metadata:
      name: /twomass/reference
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 1000
    topic_metadata:
      name: /twomass/measurement
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 1000
    topic_metadata:
      name: /twomass/state
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 1000
    topic_metadata:
      name: /twomass/command
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 1000
    topic_metadata:
      name: /twomass/estimate/kalman
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
