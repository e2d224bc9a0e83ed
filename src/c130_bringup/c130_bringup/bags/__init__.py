"""The bags, with no ROS in them but the recorder node: the one CDR codec of the contract's
message types (``cdr``), what makes an MCAP file a rosbag2 bag (``rosbag2``), writing a
bag (``writer``, and ``sink``: what the recorder does with each message, for both
transports), reading one (``reader``), cutting it into its trials (``trials``), and the
recorder node. The lowest room: it imports none of the others, and all may import it."""
