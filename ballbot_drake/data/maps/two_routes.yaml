# Two ways around a 3 m x 2 m block: a southern corridor and a longer
# northern one (ballbot-drake navigate --map two_routes --start 0.5,1.6
# --goal 4.5,1.6 takes the southern one).
free:
  - [[0.0, 0.0], [1.0, 0.0], [1.0, 4.0], [0.0, 4.0]]    # west column
  - [[4.0, 0.0], [5.0, 0.0], [5.0, 4.0], [4.0, 4.0]]    # east column
  - [[0.0, 0.0], [5.0, 0.0], [5.0, 1.0], [0.0, 1.0]]    # south corridor
  - [[0.0, 3.0], [5.0, 3.0], [5.0, 4.0], [0.0, 4.0]]    # north corridor
clearance: 0.25
