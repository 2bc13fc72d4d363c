# expect: robot.table1.m_platform
name: bad
robot: {table1: {m_platform: -10}}
