# expect: controller.k_x
name: bad
controller: {type: kanayama, k_x: -2.0}
