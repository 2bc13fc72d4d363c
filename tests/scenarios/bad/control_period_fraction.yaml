# expect: control_period
name: bad
control_period: 2.5
