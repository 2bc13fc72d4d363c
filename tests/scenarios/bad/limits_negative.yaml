# expect: limits.max_position_error
name: bad
limits: {max_position_error: -1}
