"""The wheeled robot's software built on the general library: error coordinates and look-ahead
(tracking), the paper's IRL+DO controller, the frozen-LQR reference and the Kanayama baseline. May import the rest of ``controllers`` and
numpy/scipy; never mujoco or wmr_mj."""
