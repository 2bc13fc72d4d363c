# expect: controller.observer_gain
name: bad
controller: {type: reference, observer_gain: -5}
