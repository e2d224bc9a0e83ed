"""Bringing up the C-130 graph, running campaigns over it and evaluating what they
recorded. One room per subsystem, each importing only the rooms below it:

- ``cli``: the verbs of our ``ros2`` stand-in (topic, node, param, bag) and ``replay``;
- ``analysis``: ``evaluate`` (trials.csv, summary.csv) and the report, from the bags alone;
- ``campaign``: the runner, the in-process transport, the Ray executor;
- ``graph``: a condition's ROS graph of processes, the trial client, ``bringup``;
- ``live``: the live view (a Foxglove WebSocket server and a page);
- ``experiment``: a campaign's config, its conditions and their identity (no ROS);
- ``bags``: the CDR codec, rosbag2's layout, writing and reading bags, cutting them into
  trials, and the recorder node.

``docs/architecture.md`` draws the floors and says where a new thing goes.
"""
