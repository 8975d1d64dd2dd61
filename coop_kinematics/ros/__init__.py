"""The ROS 2 layer of coop_kinematics: the nodes and what needs rclpy (the core does not).

Reusable pieces (each module's docstring lists what it offers):

- ``joint_state_input``: ``joint_state_intake(stream)`` (a ``joint_states`` subscription
  into a ``RobotStream``: the ROS-free ``streams.joint_state_intake.JointStateIntake`` with
  rclpy's ``deserialize_joint_state`` for encodings other than little-endian CDR).
- ``outputs``: ``RowOutputs`` (fixed-size outputs filled from a flat kinematics row,
  published serialized: ``SerializedOutputs``, the compiled ``pack_outputs``), the topics'
  specs (``robot_outputs``, ``relative_outputs``) and publishers (``output_publishers``).
- ``message_conversions``: message objects <-> numbers (``MatrixMessage``, ``fill_pose``,
  ``pose_to_matrix``, ``twist_to_array``, ...).
- ``servo_io``: the servo's messages (``JointStateSource``, the command conversions,
  ``CommandOutputs``).
- ``diagnostics``: ``DiagnosticsPublisher``, the status lines and values of an input's
  counts (``input_problems``, ``count_values``), ``manipulability``, levels as bytes.
- ``qos``: ``joint_state_qos``, ``output_qos``.
- ``params``: ``ParameterSpec``, ``declare_parameters``, ``install_runtime_validation``,
  ``ConfigurationError``.
- ``executors``: ``make_executor``, ``run_node_main`` (exit codes 0 / 2).
- Nodes: ``robot_node`` (robot_kinematics), ``cooperation_node`` (cooperation),
  ``sim_node`` (joint_state_sim, with
  ``SineTrajectory`` for exact reference values).
"""
