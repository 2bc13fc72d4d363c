# expect: seed
name: bad
seed: -1
