"""drake_manip: learned grasping and multi-step manipulation on Drake diagrams."""

import os

# Every model the package loads is on disk; a stray package://drake_models URI must fail at once
# rather than download (drake_manip.robots.offline_parser keeps Drake's Parser working with it).
os.environ.setdefault("DRAKE_ALLOW_NETWORK", "none")

__version__ = "0.1.0"
