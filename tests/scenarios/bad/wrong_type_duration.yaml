# expect: duration
name: bad
duration: ten seconds
