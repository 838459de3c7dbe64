"""InvenSense chips: MPU-9250 (gyro + accelerometer) with its AK8963 magnetometer."""
