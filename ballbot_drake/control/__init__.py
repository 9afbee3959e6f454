"""The control layer: gains, their design, and the controllers as Drake systems."""
