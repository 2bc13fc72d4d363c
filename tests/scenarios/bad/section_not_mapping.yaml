# expect: terrain
name: bad
terrain: slippery
