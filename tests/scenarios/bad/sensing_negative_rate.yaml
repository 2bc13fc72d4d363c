# expect: sensing.fixes.rate
name: bad
sensing: {fixes: {enabled: true, rate: -10.0}}
