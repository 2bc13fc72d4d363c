# expect: controller.factory
duration: 0.1
plants: [analytic]
controller: {type: python, factory: "plugins/broken_factories.py:complex_torque"}
