# expect: controller.initial_weights
name: bad
controller: {type: irl_do, initial_weights: /nonexistent/w.npz}
