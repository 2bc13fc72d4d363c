# expect: robot.controller_model
name: bad
robot: {controller_model: printd}
