"""ASENSING INS550 IMU: the "BD DB 0B" serial frame and the imu_driver node."""
