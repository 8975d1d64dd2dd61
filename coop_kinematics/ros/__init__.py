"""The thin ROS 2 layer of coop_kinematics (imports rclpy; the core does not).

Reusable pieces (each module's docstring lists what it offers):

- ``io``: message input and output, one name per concept: ``JointStatesIn`` (a
  ``joint_states`` subscription, serialized or message objects, into a
  ``coop_kinematics.streams.RobotStream``), ``RowOutputs`` (fixed-size outputs filled from a
  flat kinematics row, published serialized), ``joint_state_reader`` (the JointState
  reader of ``coop_kinematics.streams.joint_state_cdr`` with rclpy's deserializer for
  other encodings), ``SerializedOutputs``,
  the message-object conversions (``MatrixMessage``, ``fill_pose``, ``pose_to_matrix``,
  ``twist_to_array``, ...), and the servo's messages (``JointStateSource``, the command
  conversions, ``CommandOutputs``).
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
