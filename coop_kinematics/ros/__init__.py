"""The thin ROS 2 layer of coop_kinematics (imports rclpy; the core does not).

Reusable pieces (each module's docstring lists what it offers):

- ``convert``: fill pre-built PoseStamped / TwistStamped / AccelStamped / Float64MultiArray
  messages from numpy in place (``fill_pose``, ``fill_twist``, ``fill_accel``,
  ``MatrixMessage``), and read them back (``pose_to_matrix``, ``twist_to_array``, ...).
- ``wire``: ``JointStateReader`` (a serialized JointState read in place, e.g. from a
  ``raw=True`` subscription) and ``SerializedOutputs`` (fixed-size messages serialized once,
  numbers and stamps rewritten in place, published as bytes).
- ``kernels``: the nodes' per-message arithmetic (numba when enabled, same Python without).
- ``joint_input``: ``JointStateAdapter`` (validate a JointState against a robot's joint
  names, match by name, reject with a ``RejectReason``, estimate qd/qdd).
- ``joint_state_input``: ``JointStateInput``, one ``joint_states`` subscription's input
  side as both nodes use it (read, validate, estimate, zero stamps, loss counting).
- ``diagnostics``: ``DiagnosticsCounter``, ``DiagnosticsPublisher``, ``SequenceGapCounter``
  (input lost before the callback), ``manipulability``, levels as bytes.
- ``qos``: ``joint_state_qos``, ``output_qos``.
- ``params``: ``ParameterSpec``, ``declare_parameters``, ``install_runtime_validation``,
  ``ConfigurationError``.
- ``executors``: ``make_executor``, ``run_node_main`` (exit codes 0 / 2).
- Nodes: ``robot_node`` (robot_kinematics), ``cooperation_node`` (cooperation),
  ``sim_node`` (joint_state_sim, with
  ``SineTrajectory`` for exact reference values).
"""
