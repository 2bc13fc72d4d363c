# expect: expect.diverges.between
name: bad
expect: {diverges: {cause: singular, between: [3.0, 1.0]}}
