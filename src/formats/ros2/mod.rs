//! ROS 2 bags in: rosbag2 MCAP, sqlite3 storage and rosbag2 directories.
