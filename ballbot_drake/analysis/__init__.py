"""The analysis layer: linear analysis of the wired closed loop, friction, region of attraction, robustness and Monte Carlo."""
