"""The simulation layer: the closed-loop Diagram, its simulation and the named scenarios."""
