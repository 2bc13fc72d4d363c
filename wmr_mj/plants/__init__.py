"""Plants: the MuJoCo physics model and the paper's analytic model behind one interface.
May import checks, params and resources; nothing above them (no sensing, scenario or loop)."""

from wmr_mj.plants.base import DEFAULT_TORQUE_LIMIT, Observation, Plant, Sensed, Truth

__all__ = ["DEFAULT_TORQUE_LIMIT", "Observation", "Plant", "Sensed", "Truth"]
