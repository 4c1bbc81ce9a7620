"""paddysim: a MuJoCo testbed for collision detection of small paddy-field robots."""

__version__ = "0.1.0"
