# expect: expect.rms_error
name: bad
expect: {rms_error: -0.01}
