"""Numbers from a run, and the check of a scenario's ``expect`` bounds against them."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from wmr_mj.run.result import Result
from wmr_mj.sensing import metrics as sensing_metrics


@dataclass(frozen=True)
class Metrics:
    """Summary figures of one run.

    Attributes
    ----------
    status, cause, end_time : how the run ended.
    after : start of the evaluation window [s].
    rms_error, max_error : position error of the tracked point P over [after, end] [m] (NaN if the
        run ended before ``after``).
    rms_error_axle : the same RMS for M itself (equal to ``rms_error`` when L = 0), so that
        controllers tracking different points compare on one point too.
    final_error : position error of P at the last row [m].
    max_torque : largest |applied torque| over the run [N m].
    saturated_fraction : fraction of steps with an applied torque at the limit.
    cost : accumulated cost of eq (19) over [after, end]: the sum over steps of
        (zeta^T Q zeta + tau^T R tau) dt with Q = I, R = I (section 4.1) and tau the applied torque
        held over the step (NaN without a zeta signal).
    max_slip : largest |longitudinal slip velocity| of either wheel over [after, end] [m/s].
    min_normal_force : smallest wheel normal force over [after, end] [N] (NaN where not modelled).
    gap_to_mujoco : largest distance between M of this run and M of the MuJoCo run of the same
        scenario over [after, end] [m] (NaN for the MuJoCo run itself or without one).
    estimation : estimation error, drift and believed tracking error of a run under sensing
        (``wmr_mj.sensing.metrics``); None without sensing.
    cost_feedback : J_r, the part of (19) the weights decide: the sum over steps in [after, end] of
        (zeta^T zeta + u_r^T u_r) dt (Q = I, R = I), u_r the optimal-control part of the torque
        (NaN without a u_r signal). ``cost`` is dominated by the torque that cancels tau_d.
    weight_distance, fixed_point_distance, weight_distance_to_fixed_point : of a learning
        controller, see ``controllers.wmr.lqr_reference.learning_distances`` (NaN otherwise).
    """

    status: str
    cause: str
    end_time: float
    after: float
    rms_error: float
    max_error: float
    rms_error_axle: float
    final_error: float
    max_torque: float
    saturated_fraction: float
    cost: float
    max_slip: float
    min_normal_force: float
    gap_to_mujoco: float
    estimation: sensing_metrics.EstimationMetrics | None = None
    cost_feedback: float = float("nan")
    weight_distance: float = float("nan")
    fixed_point_distance: float = float("nan")
    weight_distance_to_fixed_point: float = float("nan")

    def to_dict(self) -> dict:
        """Plain-data form (NaN kept as float NaN; JSON writers turn it into null)."""
        return asdict(self)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def _nanmax(x: np.ndarray) -> float:
    finite = x[np.isfinite(x)]
    return float(np.max(finite)) if finite.size else float("nan")


def compute(result: Result, after: float = 0.0, mujoco: Result | None = None,
            learning: dict[str, float] | None = None) -> Metrics:
    """Metrics of ``result`` over the window starting at ``after`` [s]; ``mujoco``, the MuJoCo run of
    the same scenario, for the gap between the two paths; ``learning``, the weight distances of a
    learning controller at the end of the run (``Metrics`` fields of that name)."""
    window = result.time >= after - 0.5 * result.dt
    error = result.position_error
    axle_error = np.linalg.norm(result.reference[:, :2] - result.states[:, :2], axis=1)
    tail = error[window]
    steps = window.copy()
    steps[-1] = False  # the last row starts no step
    zeta = result.signals.get("zeta")
    cost = cost_feedback = float("nan")
    if zeta is not None and steps.any():
        state_cost = np.sum(zeta[steps] ** 2, axis=1)
        cost = float(np.sum(state_cost + np.sum(result.inputs[steps] ** 2, axis=1)) * result.dt)
        u_r = result.signals.get("u_r")
        if u_r is not None:
            cost_feedback = float(np.sum(state_cost + np.sum(u_r[steps] ** 2, axis=1)) * result.dt)
    applied = np.abs(result.inputs[:-1])
    at_limit = np.any(applied >= result.torque_limit * (1.0 - 1e-12), axis=1)
    return Metrics(
        status=result.status,
        cause=result.cause,
        end_time=float(result.end_time),
        after=float(after),
        rms_error=_rms(tail),
        max_error=float(np.max(tail)) if tail.size else float("nan"),
        rms_error_axle=_rms(axle_error[window]),
        final_error=float(error[-1]),
        max_torque=_nanmax(np.abs(result.inputs)),
        saturated_fraction=float(np.mean(at_limit)) if at_limit.size else 0.0,
        cost=cost,
        max_slip=_nanmax(np.abs(result.slip_longitudinal[window])),
        min_normal_force=-_nanmax(-result.normal_force[window]),
        gap_to_mujoco=_gap(result, mujoco, window),
        estimation=sensing_metrics.compute(result, after),
        cost_feedback=cost_feedback,
        **(learning or {}),
    )


def signal_summary(result: Result, after: float = 0.0) -> dict[str, dict[str, list[float]]]:
    """Each controller signal's final value and RMS over [after, end], per component (NaN rows left out)."""
    window = result.time >= after - 0.5 * result.dt
    summary = {}
    for name, values in result.signals.items():
        rows = values[window]
        rows = rows[np.all(np.isfinite(rows), axis=1)] if rows.size else rows
        final = values[np.all(np.isfinite(values), axis=1)]
        summary[name] = {"final": final[-1].tolist() if final.size else [float("nan")] * values.shape[1],
                         "rms": np.sqrt(np.mean(rows**2, axis=0)).tolist() if rows.size else
                         [float("nan")] * values.shape[1]}
    return summary


def _gap(result: Result, mujoco: Result | None, window: np.ndarray) -> float:
    """Largest distance between the two runs' M over the rows both have in ``window``."""
    if mujoco is None or mujoco is result:
        return float("nan")
    rows = min(result.time.size, mujoco.time.size)
    both = window[:rows]
    gap = np.linalg.norm(result.states[:rows, :2] - mujoco.states[:rows, :2], axis=1)[both]
    return _nanmax(gap)


@dataclass(frozen=True)
class Check:
    """One row of a bound check: metric, bound, measured value, verdict."""

    metric: str
    bound: str
    measured: str
    passed: bool


def check(metrics: Metrics, expect) -> list[Check]:
    """Compare ``metrics`` with a plant's bounds (``wmr_mj.scenario.definition.Bounds``)."""
    rows: list[Check] = []
    if expect.diverges is not None:
        low, high = expect.diverges.between
        rows.append(Check("status", "diverged", metrics.status, metrics.status == "diverged"))
        causes = expect.diverges.causes
        rows.append(Check("cause", " or ".join(causes), metrics.cause or "-", metrics.cause in causes))
        rows.append(Check("end_time", f"in [{low:g}, {high:g}] s", f"{metrics.end_time:.3f} s",
                          metrics.status == "diverged" and low <= metrics.end_time <= high))
        return rows
    rows.append(Check("status", "completed", metrics.status if not metrics.cause else f"{metrics.status} ({metrics.cause})",
                      metrics.status == "completed"))
    for name, bound_name, unit in (("rms_error", "rms_error", "m"), ("max_error", "max_error", "m"),
                                   ("saturated_fraction", "max_saturated_fraction", ""),
                                   ("max_torque", "max_torque", "N m"), ("cost", "cost", ""),
                                   ("gap_to_mujoco", "max_gap_to_mujoco", "m"),
                                   ("weight_distance", "max_weight_distance", ""),
                                   ("weight_distance_to_fixed_point", "max_weight_distance_to_fixed_point", "")):
        bound = getattr(expect, bound_name)
        if bound is None:
            continue
        value = getattr(metrics, name)
        rows.append(Check(name, f"<= {bound:g} {unit}".rstrip(), f"{value:.4g} {unit}".rstrip(),
                          bool(np.isfinite(value) and value <= bound)))
    estimation = metrics.estimation
    for name, field, bound_name, sense in (("estimation_rms", "rms_error", "estimation_rms_error", "<="),
                                           ("drift_per_metre", "drift_per_metre", "max_drift_per_metre", "<="),
                                           ("drift_per_metre", "drift_per_metre", "min_drift_per_metre", ">=")):
        bound = getattr(expect, bound_name)
        if bound is None:
            continue
        value = float("nan") if estimation is None else getattr(estimation, field)
        holds = value <= bound if sense == "<=" else value >= bound
        unit = " m" if field == "rms_error" else ""
        rows.append(Check(name, f"{sense} {bound:g}{unit}", f"{value:.4g}{unit}", bool(np.isfinite(value) and holds)))
    if expect.min_rms_error is not None:
        rows.append(Check("rms_error", f">= {expect.min_rms_error:g} m (fails)", f"{metrics.rms_error:.4g} m",
                          bool(np.isfinite(metrics.rms_error) and metrics.rms_error >= expect.min_rms_error)))
    return rows
