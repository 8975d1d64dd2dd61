"""Command-line tools of the kinematics core (no ROS): ``derive`` prints closed forms."""
