# expect: controller.factory
duration: 0.1
plants: [analytic]
controller: {type: python, factory: "no_such_package.controllers:make"}
