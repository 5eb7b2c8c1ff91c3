"""The grasping protocols of section 5.6 (`scenarios.clutter`, `scenarios.isolated`): one
attempt (`grasping`), the flags and settings of a run (`settings`), the runner (`runner`) and the
results it writes (`results`)."""
