rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    twomass.run_info: '{"controller": {"T1": 0.203, "T2": 0.203, "Tc": 0.0026, "Ts":
      0.001, "Tt": 0.0, "me_max": 3.0, "w0": 40.0, "xi": 0.7}, "estimators": [], "feedback":
      "true", "gains": {"KI": 274.28710400000006, "KP": 19.200097280000005, "k1":
      0.49966079999999957, "k2": 0.18416066691928767}, "models": {}, "plant": {"T1":
      0.203, "T2": 0.203, "Tc": 0.0026, "Tm": 0.0005, "Ts": 0.001, "eps": 0.02, "me_max":
      3.0, "me_noise": 0.002, "mf1_c": 0.02, "mf1_v": 0.01, "mf2_c": 0.02, "mf2_v":
      0.01, "ppr": 36000, "seed": 0, "substeps": 10, "w_N": 151.84364492350667, "w_stick":
      0.002}, "preset": "rig", "samples": 10000, "scenario": {"controller": {}, "duration":
      10.0, "load": "active", "mL": {"interp": "linear", "points": [[0.0, 0.0], [0.592,
      0.0], [0.592, 0.0], [1.943, 0.0], [1.943, 0.0], [2.536, 0.0], [2.536, 0.0],
      [3.22, 0.0], [3.22, -0.5], [4.754, -0.5], [4.754, 0.7], [5.807, 0.7], [5.807,
      -0.7], [6.979, -0.7], [6.979, -0.7], [7.597, -0.7], [7.597, 0.7], [8.216, 0.7],
      [8.216, 0.7], [9.225, 0.7], [9.225, 0.0]]}, "name": "testing", "seed": 29, "w_ref":
      {"interp": "linear", "points": [[0.0, 0.0], [0.1, 0.0], [0.333, 0.093], [1.175,
      0.093], [1.175, -0.068], [1.901, -0.068], [2.492, 0.252], [4.139, 0.252], [4.45,
      -0.587], [5.181, -0.587], [5.181, -0.859], [6.424, -0.859], [6.828, 0.282],
      [8.203, 0.282], [8.203, -0.247], [9.529, -0.247], [10.112, 0.673]]}}, "seed":
      0, "source": "simulate"}'
  duration:
    nanoseconds: 9999000000
  files:
  - duration:
      nanoseconds: 9999000000
    message_count: 40001
    path: testing_rig.bag.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 40001
  relative_file_paths:
  - testing_rig.bag.mcap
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
  - message_count: 10000
    topic_metadata:
      name: /twomass/reference
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 10000
    topic_metadata:
      name: /twomass/measurement
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 10000
    topic_metadata:
      name: /twomass/state
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 10000
    topic_metadata:
      name: /twomass/command
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
