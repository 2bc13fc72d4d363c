# expect: expect.diverges.cause
name: bad
expect: {diverges: {cause: exploded, between: [1.0, 3.0]}}
