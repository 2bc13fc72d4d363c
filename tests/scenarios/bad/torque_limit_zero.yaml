# expect: torque_limit
name: bad
torque_limit: 0
