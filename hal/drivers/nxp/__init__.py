"""NXP chips: the PCA9685 16-channel 12-bit PWM controller."""
