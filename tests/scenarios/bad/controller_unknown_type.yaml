# expect: controller.type
name: bad
controller: {type: pid}
