"""wmr-mj: a MuJoCo testbed for the IRL actor-critic + disturbance-observer WMR controller."""

__version__ = "0.1.0"
