"""ODrive v3.5 axes over CAN Simple (firmware 0.5.x): codec, joint mapping, bridge node."""
