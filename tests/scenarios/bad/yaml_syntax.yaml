# expect: line
name: bad
duration: [1, 2
