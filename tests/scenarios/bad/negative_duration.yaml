# expect: duration
name: bad
duration: -5
