# expect: actuation.torque_lag
name: bad
actuation: {torque_lag: -0.01}
