# expect: sensing.pose_source
name: bad
sensing: {pose_source: gps}
