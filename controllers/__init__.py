"""Plant-agnostic controllers over numpy arrays: the IRL actor-critic, the nonlinear disturbance
observer, the WMR tracking layer built on them, and reference/baseline controllers.

Nothing in this package imports mujoco or wmr_mj: a controller sees only the signals of
``controllers.interface``.
"""
