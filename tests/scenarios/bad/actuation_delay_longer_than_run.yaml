# expect: actuation.command_delay
name: bad
duration: 1.0
actuation: {command_delay: 1000}
