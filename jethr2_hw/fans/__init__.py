"""Ducted-fan ESCs: thrust curves, the arming and failsafe logic, output backends, node."""
