# expect: plants
name: bad
plants: [analytic, analytic]
