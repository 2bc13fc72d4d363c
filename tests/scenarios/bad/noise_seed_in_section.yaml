# expect: disturbance.seed
name: bad
disturbance: {type: noise, std: 0.5, seed: 3}
