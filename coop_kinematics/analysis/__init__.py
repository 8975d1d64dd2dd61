"""Offline analysis of recordings of two cooperating robots (``analyze_bag``, issue 15).

- ``recording``: open and check a recording (rosbag2 sqlite3/MCAP, .mcap, .db3, ROS 1
  .bag) and stream its two JointState topics, skipping what cannot be read;
  ``joint_state_reader()``: the nodes' JointState reader
  (``coop_kinematics.streams.joint_state_cdr``), other encodings through rosbags;
- ``pipeline``: the only place numbers are made: the ROS-free classes the cooperation node
  runs (``coop_kinematics.streams``: each robot's stream, the pairing, the staleness
  judge) on the recorded messages, the relative kinematics evaluated in chunks;
- ``messages``: the six outputs serialized as the node publishes them (numpy templates,
  the rosbags serializer beside them as the reference);
- ``bag_writer``: ``relative.mcap`` + ``metadata.yaml``; ``csv_out``: ``relative.csv``;
- ``report``: summary statistics and plot series in bounded memory; ``plots``: the PNGs;
- ``analyze``: one recording in, the files out (exit codes 0 / 2 / 3).

The command line is ``coop_kinematics.cli.analyze_bag``; docs/analysis.md describes it.
"""
