# expect: duration
name: bad
duration: 0.0105
