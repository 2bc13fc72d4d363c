# expect: terrain.patches[0]
name: bad
terrain:
  patches:
    - {x_range: [4.0, 2.0], y_range: [0.0, 3.0], friction: 0.05}
