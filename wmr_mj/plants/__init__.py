"""Plants: the MuJoCo physics model and the paper's analytic model behind one interface."""

from wmr_mj.plants.base import Observation, Plant, Sensed, Truth

__all__ = ["Observation", "Plant", "Sensed", "Truth"]
