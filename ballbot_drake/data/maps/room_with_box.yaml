# A 4 m x 4 m room with a 1 m box in its middle: the free space is the
# four overlapping strips around the box
# (ballbot-drake navigate --map room_with_box --start 0.5,2 --goal 3.5,1.6).
free:
  - [[0.0, 0.0], [4.0, 0.0], [4.0, 1.5], [0.0, 1.5]]    # south strip
  - [[0.0, 2.5], [4.0, 2.5], [4.0, 4.0], [0.0, 4.0]]    # north strip
  - [[0.0, 0.0], [1.5, 0.0], [1.5, 4.0], [0.0, 4.0]]    # west strip
  - [[2.5, 0.0], [4.0, 0.0], [4.0, 4.0], [2.5, 4.0]]    # east strip
clearance: 0.25
