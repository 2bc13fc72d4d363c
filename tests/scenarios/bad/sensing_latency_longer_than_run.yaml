# expect: sensing.fixes.latency
name: bad
duration: 1.0
sensing: {fixes: {enabled: true, latency: 2.0}}
