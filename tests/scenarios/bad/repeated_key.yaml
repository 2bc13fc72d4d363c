# expect: line 4
name: bad
duration: 10
duration: 20
