"""Jet-HR2 simulation: PyBullet physics backend, plant node and device emulators."""
