"""Jet-HR2 ground package: the interface contract (names, topics, QoS), message conversions,
rotations, parameter specs, node helpers and the robot description."""
