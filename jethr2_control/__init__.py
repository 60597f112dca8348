"""Jet-HR2 thrust-vector attitude control: force model, control laws, takeoff logic, the node."""
