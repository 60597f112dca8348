"""Jet-HR2 hardware bridges: INS550 IMU, ODrive CAN joints, ducted-fan ESCs."""
