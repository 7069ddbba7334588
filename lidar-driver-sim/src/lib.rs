//! lidar-driver-sim
