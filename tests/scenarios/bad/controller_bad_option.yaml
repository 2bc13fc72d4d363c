# expect: controller.actor_law
name: bad
controller: {type: irl_do, actor_law: newton}
