# expect: sensing.pose_source
name: bad
sensing: {pose_source: odometry_gyro, encoders: {enabled: true}}
