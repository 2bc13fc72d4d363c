# expect: terrain.floor_friction
name: bad
terrain: {floor_friction: -0.2}
