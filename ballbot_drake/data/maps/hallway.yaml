# A 1 m wide hallway with a corner: east from (0, 0) to x = 3, then north
# to y = 2 (ballbot-drake navigate --map hallway --start 0,0 --goal 3,2).
free:                     # convex polygons, vertices counter-clockwise, [x, y]
  - [[-0.5, -0.5], [3.5, -0.5], [3.5, 0.5], [-0.5, 0.5]]
  - [[2.5, -0.5], [3.5, -0.5], [3.5, 2.5], [2.5, 2.5]]
clearance: 0.25           # footprint radius plus margin (m)
