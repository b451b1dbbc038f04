"""leglab: an interactive lab for legged-robot locomotion learning."""

__version__ = "0.1.0"
