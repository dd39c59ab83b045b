"""Inspection and exchange: rerun recordings of an episode (recorder, blueprint, viewer launcher, the
worst episodes of a suite) and the ROS 2 bag (rosbag2, MCAP) export of a sensor log."""
