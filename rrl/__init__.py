"""rrl: an interpreter for RRL, the robot language of the RIKO 106, and a virtual RIKO 106
controller with position-based hybrid force control and an adaptive force gain."""

__version__ = "0.1.0"
