"""The ROS 2 layer of coop_kinematics: the nodes and what needs rclpy (the core does not).

Each module's docstring says what it offers; docs/architecture.md maps them. Message I/O:
``joint_state_input`` (JointState in), ``outputs`` (the kinematics rows out, serialized),
``message_conversions`` (message objects <-> numbers), ``servo_io`` (the servo's
messages); ``diagnostics``, ``qos``, ``params`` (parameters on an rclpy node),
``executors`` (executors and the programs' ``main``), ``robot_description`` (the topic).
Nodes: ``robot_node`` (robot_kinematics), ``cooperation_node`` (cooperation),
``servo_node`` (cooperative_servo), ``sim_node`` (joint_state_sim); demos: ``demo``
(coop_demo), ``servo_demo`` (coop_servo_demo).
"""
