"""drake_manip: learned grasping and multi-step manipulation on Drake diagrams."""

__version__ = "0.1.0"
