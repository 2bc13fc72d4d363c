# expect: disturbance.injection
name: bad
disturbance: {type: paper_sinusoid, injection: wheels}
