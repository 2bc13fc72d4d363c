# expect: sensing.encoders.counts_per_revolution
name: bad
sensing: {encoders: {enabled: true, counts_per_revolution: 2147483649}}
