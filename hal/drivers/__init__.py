"""Chip drivers, one per chip, in vendor/chip paths, plus the PWM and CAN output drivers."""
