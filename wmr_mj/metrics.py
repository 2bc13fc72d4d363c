"""Numbers from a run, and the check of a scenario's ``expect`` bounds against them."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from wmr_mj.result import Result


@dataclass(frozen=True)
class Metrics:
    """Summary figures of one run.

    Attributes
    ----------
    status, cause, end_time : how the run ended.
    after : start of the evaluation window [s].
    rms_error, max_error : position error of the tracked point over [after, end] [m] (NaN if the
        run ended before ``after``).
    final_error : position error at the last row [m].
    max_torque : largest |applied torque| over the run [N m].
    saturated_fraction : fraction of steps with a commanded torque beyond the limit.
    cost : accumulated cost of eq (19), integral of zeta^T Q zeta + tau^T R tau (Q = I, R = I as in
        section 4.1) over [after, end] (NaN without a zeta signal).
    max_slip : largest |longitudinal slip velocity| of either wheel over [after, end] [m/s].
    """

    status: str
    cause: str
    end_time: float
    after: float
    rms_error: float
    max_error: float
    final_error: float
    max_torque: float
    saturated_fraction: float
    cost: float
    max_slip: float

    def to_dict(self) -> dict:
        """Plain-data form (NaN kept as float NaN; JSON writers turn it into null)."""
        return asdict(self)


def compute(result: Result, after: float = 0.0, torque_limit: float = np.inf) -> Metrics:
    """Metrics of ``result`` over the window starting at ``after`` [s]."""
    window = result.time >= after - 0.5 * result.dt
    error = result.position_error
    tail = error[window]
    nan = float("nan")
    rms = float(np.sqrt(np.mean(tail**2))) if tail.size else nan
    peak = float(np.max(tail)) if tail.size else nan
    zeta = result.signals.get("zeta")
    cost = nan
    if zeta is not None and window.any():
        integrand = np.sum(zeta[window] ** 2, axis=1) + np.sum(result.inputs[window] ** 2, axis=1)
        cost = float(np.sum(integrand) * result.dt)
    slip = np.abs(result.slip_longitudinal[window])
    return Metrics(
        status=result.status,
        cause=result.cause,
        end_time=float(result.end_time),
        after=float(after),
        rms_error=rms,
        max_error=peak,
        final_error=float(error[-1]),
        max_torque=float(np.max(np.abs(result.inputs))),
        saturated_fraction=float(np.mean(np.any(np.abs(result.commanded) > torque_limit, axis=1))),
        cost=cost,
        max_slip=float(np.max(slip)) if slip.size else nan,
    )


@dataclass(frozen=True)
class Check:
    """One row of a bound check: metric, bound, measured value, verdict."""

    metric: str
    bound: str
    measured: str
    passed: bool


def check(metrics: Metrics, expect) -> list[Check]:
    """Compare ``metrics`` with a scenario's ``Expect`` (see ``wmr_mj.scenario.Expect``)."""
    rows: list[Check] = []
    if expect.diverges is not None:
        low, high = expect.diverges.between
        rows.append(Check("status", "diverged", metrics.status, metrics.status == "diverged"))
        rows.append(Check("cause", expect.diverges.cause, metrics.cause or "-", metrics.cause == expect.diverges.cause))
        rows.append(Check("end_time", f"in [{low:g}, {high:g}] s", f"{metrics.end_time:.3f} s",
                          metrics.status == "diverged" and low <= metrics.end_time <= high))
        return rows
    rows.append(Check("status", "completed", metrics.status if not metrics.cause else f"{metrics.status} ({metrics.cause})",
                      metrics.status == "completed"))
    for name, unit in (("rms_error", "m"), ("max_error", "m"), ("max_torque", "N m"), ("cost", "")):
        bound = getattr(expect, name)
        if bound is None:
            continue
        value = getattr(metrics, name)
        rows.append(Check(name, f"<= {bound:g} {unit}".rstrip(), f"{value:.4g} {unit}".rstrip(),
                          bool(np.isfinite(value) and value <= bound)))
    return rows
