# expect: slip.type
name: bad
plants: [analytic]
slip: {type: replay}
