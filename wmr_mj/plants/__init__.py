"""Plants: the MuJoCo physics model and the paper's analytic model behind one interface."""

from wmr_mj.plants.base import DEFAULT_TORQUE_LIMIT, Observation, Plant, Sensed, Truth

__all__ = ["DEFAULT_TORQUE_LIMIT", "Observation", "Plant", "Sensed", "Truth"]
