"""Jet-HR2 trial tools, on top of every other package: the recorder, takeoff trials, the
paper's experiment, bag analysis and figures, and the offline loop."""
