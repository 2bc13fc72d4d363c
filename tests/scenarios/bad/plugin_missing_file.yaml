# expect: controller.factory
duration: 0.1
plants: [analytic]
controller: {type: python, factory: "plugins/nowhere.py:make"}
