"""The model layer: the robot's parameters, the paper's equations of motion
and the plants built from them."""
