"""Units of what the recording, the report and the tables show: one table, read by the dashboard's
plot titles, the report's axis labels and the sweep maps' colour keys.

Signals are named by their entity below the plant root (``signals/zeta``); a signal whose
components differ in unit (zeta: e in m, e' + lambda e in m/s) lists one unit per component.
"""

from __future__ import annotations

# The error coordinates of eqs (5), (12): zeta1 = e [m], zeta2 = e' + lambda e [m/s]. The lumped d of
# eq (14) enters zeta2' of (15): [m/s^2]. det(kappa) = -r^2 (e1 + L) / (2 b) (eq 6): [m^2]. The
# weights of the value basis (eqs 20-21) and the Bellman residual (27) are in the units of the cost
# (19) with Q = I, R = I, which mixes m, m/s and N m: written "cost units" (weights per basis term).
SIGNAL_UNITS: dict[str, str | tuple[str, ...]] = {
    "tracking/position_error": "m",
    "torques/applied": "N m",
    "torques/commanded": "N m",
    "torques/disturbance": "N m",
    "slip/longitudinal": "m/s",
    "slip/lateral": "m/s",
    "contact/normal_force": "N",
    "contact/wheel_contact": "1 = touching",
    "contact/tilt": "rad",
    "estimation/true_pose": ("m", "m", "rad"),
    "estimation/true_velocity": ("m/s", "m/s", "rad/s"),
    "estimation/position_error": "m",
    "learning/reference_weights": "cost units",
    "signals/zeta": ("m", "m", "m/s", "m/s"),
    "signals/e_p": "m",
    "signals/kappa_det": "m^2",
    "signals/critic_weights": "cost units",
    "signals/actor_weights": "cost units",
    "signals/bellman_residual": "cost units",
    "signals/probe": "N m",
    "signals/d_hat": "m/s^2",
    "signals/d_true": "m/s^2",
    "signals/u_r": "N m",
    "signals/u_d": "N m",
    "signals/torque": "N m",
    "signals/wheel_rate_command": "rad/s",
    "signals/rate_integral": "rad",
    "signals/velocity_command": ("m/s", "rad/s"),
    "signals/estimated_pose": ("m", "m", "rad"),
    "signals/estimated_velocity": ("m/s", "m/s", "rad/s"),
    "signals/near_singular_steps": "steps",
    "signals/reward": "cost units",
}

# Metrics of the summary and the sweep table (wmr_mj.run.metrics.Metrics): unit shown, scale from SI.
METRIC_UNITS: dict[str, tuple[str, float]] = {
    "rms_error": ("mm", 1e3),
    "max_error": ("mm", 1e3),
    "rms_error_axle": ("mm", 1e3),
    "final_error": ("mm", 1e3),
    "gap_to_mujoco": ("mm", 1e3),
    "max_torque": ("N m", 1.0),
    "max_slip": ("m/s", 1.0),
    "min_normal_force": ("N", 1.0),
    "saturated_fraction": ("fraction of steps", 1.0),
    "cost": ("cost units", 1.0),
    "cost_feedback": ("cost units", 1.0),
    "weight_distance": ("relative", 1.0),
    "fixed_point_distance": ("relative", 1.0),
    "weight_distance_to_fixed_point": ("relative", 1.0),
    "end_time": ("s", 1.0),
}


def signal_unit(entity: str, component: int | None = None) -> str:
    """The unit of ``entity`` (below the plant root); of one component when they differ; "" if unknown.

    Without ``component`` a signal of mixed units gives its distinct units joined by "; "."""
    unit = SIGNAL_UNITS.get(entity, "")
    if isinstance(unit, str):
        return unit
    if component is not None:
        return unit[component] if component < len(unit) else ""
    return "; ".join(dict.fromkeys(unit))


def metric_unit(metric: str) -> tuple[str, float]:
    """(unit, scale from SI) of a summary metric; ("", 1.0) for one without a unit here."""
    return METRIC_UNITS.get(metric, ("", 1.0))
