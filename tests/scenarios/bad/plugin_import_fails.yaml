# expect: controller.factory
duration: 0.1
plants: [analytic]
controller: {type: python, factory: "plugins/raises_on_import.py:make"}
