# expect: sensing.gyro.noise_density
name: bad
sensing: {gyro: {enabled: true, noise_density: -0.001}}
