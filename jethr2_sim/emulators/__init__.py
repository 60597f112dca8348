"""Emulators of Jet-HR2's devices, speaking their real wire protocols."""
