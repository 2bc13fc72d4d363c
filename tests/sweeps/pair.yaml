# Six short cells on both plants: the executors' tests (tests/test_sweep_executors.py).
name: pair
base: circle
set: {duration: 1.5, plants: [analytic, mujoco], expect: {after: 0.5}}
product:
  terrain.floor_friction: [1.0, 0.3, 0.1]
  controller: [{type: reference}, {type: kanayama}]
