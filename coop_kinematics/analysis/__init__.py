"""Offline analysis of recordings of two cooperating robots (``analyze_bag``, issue 15).

- ``recording``: open and check a recording (rosbag2 sqlite3/MCAP, .mcap, .db3, ROS 1
  .bag) and read its two JointState topics as ``MessageBatch`` es, skipping what cannot be
  read (MCAP through the ``mcap`` library, the rest through rosbags' public reader);
  ``joint_state_reader()``: the nodes' JointState reader
  (``coop_kinematics.streams.joint_state_cdr``), other encodings through rosbags;
- ``pipeline``: the node's numbers: the ROS-free classes the cooperation node runs
  (``coop_kinematics.streams``: each robot's stream, the pairing, the staleness judge) on
  the recorded messages, the relative kinematics evaluated in chunks;
- ``report``: the statistics of the pairs (the smallest singular value of each relative
  Jacobian, the speeds, skews, rejections) and the plot series, in bounded memory;
- ``messages``: the six outputs serialized as the node publishes them (numpy templates,
  the rosbags serializer beside them as the reference);
- ``bag_writer``: ``relative.mcap`` + ``metadata.yaml`` (``mcap.records``);
  ``csv_out``: ``relative.csv``; ``plots``: the PNGs;
- ``analyze``: one opened recording in, the files out (exit codes 0 / 2 / 3);
- ``dependencies``: the installed run-time dependencies against setup.py's ranges.

The command line is ``coop_kinematics.cli.analyze_bag``; docs/analysis.md describes it.
"""
