"""The bags: rosbag2's MCAP layout, the CDR codec, writing and reading bags, cutting
them into trials, and the recorder node."""
