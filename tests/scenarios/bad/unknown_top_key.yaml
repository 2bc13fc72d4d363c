# expect: durration
name: bad
durration: 10
