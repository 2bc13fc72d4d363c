"""Numbers from a run, and the check of a scenario's ``expect`` bounds against them.

Every metric is computed at the full rate, whatever rate a run's ``Result`` and recording keep:
an ``Accumulator`` takes the run's chunks as the run goes (``wmr_mj.run.record``); ``compute`` feeds
it a full-rate ``Result`` at once. Both give the same numbers to the bit: per-row quantities are
computed row by row, the sums (RMS errors, costs; the estimation figures of
``wmr_mj.run.estimation_metrics``) over the same full-rate arrays at the end, maxima, minima and counts as
the chunks come. The weight distances of a learning controller are end-of-run numbers handed in.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from wmr_mj.plants.base import HOPPING, TIPPING
from wmr_mj.plants.terrain import FrictionPatch
from wmr_mj.run.record import Chunk
from wmr_mj.run.result import Result
from wmr_mj.run import estimation_metrics as sensing_metrics

# Position error of P under which a run counts as recovered after a friction patch [m]: the
# max_error bound of the shipped tracking scenarios (steady tracking is ~2 mm at most).
RECOVERY_TOLERANCE = 0.005


@dataclass(frozen=True)
class WholeRun:
    """Figures over the whole run (every step from t = 0), beside those of the evaluation window.

    Attributes
    ----------
    peak_slip : largest |longitudinal slip velocity| of either wheel [m/s].
    min_normal_force : smallest wheel normal force over the steps [N] (NaN where not modelled).
    airborne_fraction : fraction of wheel-steps (each wheel in each step) in which the wheel had no
        contact or a contact carrying no load (``wheel_contact`` 0 or normal force <= 0).
    airborne_tipping, airborne_hopping : the airborne wheel-steps the plant classed as tipping (the
        moment lifting the wheel, the chassis' rotation included, reached the tipping moment; a tip's
        rebound counts as tipping) and as hopping (a lift neither explains), as fractions of all
        wheel-steps (``wmr_mj.plants.base.Truth.lift``; NaN on the planar plants).
    peak_roll, peak_pitch : largest |roll| and |pitch| of the chassis [rad] (NaN on the planar plants).
    worst_lateral_deviation : largest cross-track error of P: |(p_P - p_T) . n_T| with n_T the unit
        normal to the reference velocity at T [m] (instants where the reference is at rest are left
        out). Unlike the position error it leaves out a lag along the path.
    patch_exit_time : with friction patches, when M left them: the first instant after the last one at
        which M is over a patch [s]; NaN without patches, if M never was over one, or is at the end.
    recovery_time : time from ``patch_exit_time`` until the position error of P is at most
        ``RECOVERY_TOLERANCE`` and stays so to the end of the run [s] (0 if it never exceeds it after
        leaving); NaN when ``patch_exit_time`` is, or when the error is above the tolerance at the end.
    """

    peak_slip: float
    min_normal_force: float
    airborne_fraction: float
    airborne_tipping: float
    airborne_hopping: float
    peak_roll: float
    peak_pitch: float
    worst_lateral_deviation: float
    patch_exit_time: float
    recovery_time: float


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
    whole_run : figures over the whole run (``WholeRun``).
    estimation : estimation error, drift and believed tracking error of a run under sensing
        (``wmr_mj.run.estimation_metrics``); None without sensing.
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
    whole_run: WholeRun
    estimation: sensing_metrics.EstimationMetrics | None = None
    cost_feedback: float = float("nan")
    weight_distance: float = float("nan")
    fixed_point_distance: float = float("nan")
    weight_distance_to_fixed_point: float = float("nan")

    def to_dict(self) -> dict:
        """Plain-data form (NaN kept as float NaN; JSON writers turn it into null)."""
        return asdict(self)


# The stretch of the run each figure of ``Metrics`` covers, as every table names it (CLI, summary,
# report): the evaluation window [after, end] unless listed here. ``whole_run`` is the whole run.
WINDOW = "[after, end]"
WHOLE_RUN = "whole run"
AT_THE_END = "at the end"
_HOW_IT_ENDED = "how the run ended"
_STRETCHES = {
    "status": _HOW_IT_ENDED, "cause": _HOW_IT_ENDED, "end_time": _HOW_IT_ENDED, "after": _HOW_IT_ENDED,
    "max_torque": WHOLE_RUN, "saturated_fraction": WHOLE_RUN, "whole_run": WHOLE_RUN,
    "final_error": AT_THE_END, "weight_distance": AT_THE_END, "fixed_point_distance": AT_THE_END,
    "weight_distance_to_fixed_point": AT_THE_END,
    # estimation (wmr_mj.sensing.metrics.EstimationMetrics), by its field names
    "final_heading_error": AT_THE_END, "distance": WHOLE_RUN, "drift_per_metre": AT_THE_END,
}


def stretch_of(metric: str) -> str:
    """Which part of the run ``metric`` (a ``Metrics`` or ``EstimationMetrics`` field, or a check's
    metric name) covers: ``WINDOW``, ``WHOLE_RUN``, ``AT_THE_END`` or how the run ended."""
    return _STRETCHES.get(metric, WINDOW)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def compute(result: Result, after: float = 0.0, mujoco: Result | None = None,
            patches: Sequence[FrictionPatch] = (), learning: dict[str, float] | None = None) -> Metrics:
    """Metrics of a full-rate ``result`` over the window starting at ``after`` [s]; ``mujoco``, the
    MuJoCo run of the same scenario, for the gap between the two paths; ``patches``, the terrain's
    friction patches, for the recovery time; ``learning``, the weight distances of a learning
    controller at the end of the run (``Metrics`` fields of that name)."""
    if result.stride != 1:
        raise ValueError(f"result: keeps every {result.stride}th step (expected every step: metrics are computed at "
                         "the full rate; a scenario run's metrics are in its Outcome)")
    position = None if mujoco is None or mujoco is result else mujoco.states[:, :2]
    accumulator = Accumulator(len(result.time), after, position, patches)
    accumulator(Chunk(result, 0, True))
    return accumulator.metrics(learning)


class Accumulator:
    """The metrics of one run, from its full-rate chunks as they come (a ``wmr_mj.run.record.Consumer``).

    Keeps three floats per row (position errors of P and M, the cost integrand) for the sums, a
    fourth with a ``u_r`` signal (the integrand of ``cost_feedback``) and those of
    ``wmr_mj.run.estimation_metrics.EstimationAccumulator`` under sensing; the rest is running maxima,
    minima, counts and indices.

    Parameters
    ----------
    capacity : most rows the run can have.
    after : start of the evaluation window [s].
    mujoco_position : (N, 2) M of the MuJoCo run of the same scenario at every step, for the gap.
    patches : the terrain's friction patches, for the recovery time.
    recovery_tolerance : position error of P that counts as recovered [m].
    """

    def __init__(self, capacity: int, after: float = 0.0, mujoco_position: np.ndarray | None = None,
                 patches: Sequence[FrictionPatch] = (), recovery_tolerance: float = RECOVERY_TOLERANCE) -> None:
        self.after = float(after)
        self._mujoco = mujoco_position
        self._patches = tuple(patches)
        self._tolerance = recovery_tolerance
        self._error, self._axle, self._integrand = np.empty(capacity), np.empty(capacity), np.empty(capacity)
        self._feedback: np.ndarray | None = None  # the integrand of cost_feedback, once a u_r signal comes
        self._has_zeta = False
        self._estimation = sensing_metrics.EstimationAccumulator(capacity, after)
        self._rows = 0
        self._maxima = dict.fromkeys(("torque", "slip", "slip_all", "gap", "lateral", "-force", "-force_all", "roll",
                                      "pitch"), -np.inf)
        self._saturated = self._airborne = self._tipping = self._hopping = 0
        self._classified = False  # the plant classifies lifts (a finite ``lift``)
        self._last_on_patch = self._last_off_tolerance = -1
        self._final: Result | None = None

    def __call__(self, chunk: Chunk) -> None:
        r, start = chunk.rows, chunk.start
        n = len(r.time)
        stop = start + n
        window = r.time >= self.after - 0.5 * r.dt
        error = r.position_error
        self._error[start:stop] = error
        self._axle[start:stop] = np.linalg.norm(r.reference[:, :2] - r.states[:, :2], axis=1)
        zeta = r.signals.get("zeta")
        if zeta is not None:
            self._has_zeta = True
            state_cost = np.sum(zeta**2, axis=1)
            self._integrand[start:stop] = state_cost + np.sum(r.inputs**2, axis=1)
            u_r = r.signals.get("u_r")
            if u_r is not None:
                if self._feedback is None:
                    self._feedback = np.empty(len(self._integrand))
                self._feedback[start:stop] = state_cost + np.sum(u_r**2, axis=1)
        applied = np.abs(r.inputs)  # NaN in the run's last row, which starts no step: it counts nowhere
        self._saturated += int(np.count_nonzero(np.any(applied >= r.torque_limit * (1.0 - 1e-12), axis=1)))
        airborne = (r.wheel_contact < 0.5) | (r.normal_force <= 0.0)
        self._airborne += int(np.count_nonzero(airborne))
        self._tipping += int(np.count_nonzero(r.lift == TIPPING))
        self._hopping += int(np.count_nonzero(r.lift == HOPPING))
        self._classified = self._classified or bool(np.isfinite(r.lift).any())
        self._raise("roll", np.abs(r.tilt[:, 0]))
        self._raise("pitch", np.abs(r.tilt[:, 1]))
        slip = np.abs(r.slip_longitudinal)
        self._raise("torque", applied)
        self._raise("slip", slip[window])
        self._raise("slip_all", slip)
        self._raise("-force", -r.normal_force[window])
        self._raise("-force_all", -r.normal_force)
        self._raise("lateral", _cross_track(r))
        if self._mujoco is not None:
            both = min(stop, len(self._mujoco)) - start
            if both > 0:
                gap = np.linalg.norm(r.states[:both, :2] - self._mujoco[start:start + both], axis=1)
                self._raise("gap", gap[window[:both]])
        if self._patches:
            on_patch = np.flatnonzero(_on_patches(r.states[:, :2], self._patches))
            if on_patch.size:
                self._last_on_patch = start + int(on_patch[-1])
        off = np.flatnonzero(~(error <= self._tolerance))
        if off.size:
            self._last_off_tolerance = start + int(off[-1])
        self._estimation(chunk)
        self._rows = stop
        if chunk.final:
            self._final = r

    def _raise(self, name: str, values: np.ndarray) -> None:
        finite = values[np.isfinite(values)]
        if finite.size:
            self._maxima[name] = max(self._maxima[name], float(np.max(finite)))

    def _maximum(self, name: str, sign: float = 1.0) -> float:
        value = self._maxima[name]
        return sign * value if np.isfinite(value) else float("nan")

    def metrics(self, learning: dict[str, float] | None = None) -> Metrics:
        """The metrics, once the final chunk has come; ``learning``, the weight distances of a learning
        controller at the end of the run (``Metrics`` fields of that name)."""
        final = self._final
        if final is None:
            raise ValueError("Accumulator: the run's final chunk has not come (expected the whole run)")
        n, dt = self._rows, final.dt
        window = np.arange(n) * dt >= self.after - 0.5 * dt
        error, axle = self._error[:n], self._axle[:n]
        tail = error[window]
        steps = window.copy()
        steps[-1] = False  # the last row starts no step
        summed = self._has_zeta and steps.any()
        cost = float(np.sum(self._integrand[:n][steps]) * dt) if summed else float("nan")
        feedback = self._feedback
        cost_feedback = float(np.sum(feedback[:n][steps]) * dt) if summed and feedback is not None else float("nan")
        step_count = n - 1
        return Metrics(
            status=final.status,
            cause=final.cause,
            end_time=float(final.end_time),
            after=self.after,
            rms_error=_rms(tail),
            max_error=float(np.max(tail)) if tail.size else float("nan"),
            rms_error_axle=_rms(axle[window]),
            final_error=float(error[-1]),
            max_torque=self._maximum("torque"),
            saturated_fraction=self._saturated / step_count if step_count else 0.0,
            cost=cost,
            max_slip=self._maximum("slip"),
            min_normal_force=self._maximum("-force", -1.0),
            gap_to_mujoco=self._maximum("gap"),
            whole_run=self._whole_run(n, dt),
            estimation=self._estimation.metrics(),
            cost_feedback=cost_feedback,
            **(learning or {}),
        )

    def _whole_run(self, n: int, dt: float) -> WholeRun:
        exit_time = recovery = float("nan")
        if 0 <= self._last_on_patch < n - 1:
            exit_row = self._last_on_patch + 1
            exit_time = exit_row * dt
            if self._last_off_tolerance < n - 1:
                recovery = max(0, self._last_off_tolerance + 1 - exit_row) * dt
        wheel_steps = 2 * (n - 1)
        classified = self._classified and wheel_steps > 0
        return WholeRun(
            peak_slip=self._maximum("slip_all"),
            min_normal_force=self._maximum("-force_all", -1.0),
            airborne_fraction=self._airborne / wheel_steps if n > 1 else 0.0,
            airborne_tipping=self._tipping / wheel_steps if classified else float("nan"),
            airborne_hopping=self._hopping / wheel_steps if classified else float("nan"),
            peak_roll=self._maximum("roll"),
            peak_pitch=self._maximum("pitch"),
            worst_lateral_deviation=self._maximum("lateral"),
            patch_exit_time=exit_time,
            recovery_time=recovery,
        )


def _cross_track(r: Result) -> np.ndarray:
    """|(p_P - p_T) . n_T| per row, n_T the unit normal to the reference velocity (NaN where it is zero)."""
    velocity = r.reference[:, 2:4]
    speed = np.hypot(velocity[:, 0], velocity[:, 1])
    offset = r.tracked_point - r.reference[:, :2]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.abs(offset[:, 1] * velocity[:, 0] - offset[:, 0] * velocity[:, 1]) / np.where(speed > 0, speed, np.nan)


def _on_patches(position: np.ndarray, patches: Sequence[FrictionPatch]) -> np.ndarray:
    """(N,) whether each position lies on one of ``patches`` (edges included, as ``FrictionPatch.contains``)."""
    x, y = position[:, 0], position[:, 1]
    inside = np.zeros(len(position), dtype=bool)
    for patch in patches:
        (x0, x1), (y0, y1) = patch.x_range, patch.y_range
        inside |= (x0 <= x) & (x <= x1) & (y0 <= y) & (y <= y1)
    return inside


class SignalSummary:
    """Each signal's final value and RMS over [after, end], per component, from a run's full-rate
    chunks as they come (a ``wmr_mj.run.record.Consumer``); rows with a NaN component are left out.

    Keeps a running sum of squares, a count and the last finite row per signal (a run handed on in
    one chunk gives the figures of the whole record bit for bit; over several, to rounding).
    """

    def __init__(self, after: float = 0.0) -> None:
        self.after = float(after)
        self._sums: dict[str, np.ndarray] = {}
        self._counts: dict[str, int] = {}
        self._finals: dict[str, np.ndarray] = {}

    def __call__(self, chunk: Chunk) -> None:
        r = chunk.rows
        window = r.time >= self.after - 0.5 * r.dt
        for name, values in r.signals.items():
            finite = np.all(np.isfinite(values), axis=1)
            if name not in self._sums:
                self._sums[name] = np.zeros(values.shape[1])
                self._counts[name] = 0
                self._finals[name] = np.full(values.shape[1], np.nan)
            rows = values[window & finite]
            self._sums[name] = self._sums[name] + np.sum(rows**2, axis=0)
            self._counts[name] += len(rows)
            kept = np.flatnonzero(finite)
            if kept.size:
                self._finals[name] = values[kept[-1]].copy()

    def to_dict(self) -> dict[str, dict[str, list[float]]]:
        """``{name: {"final": [...], "rms": [...]}}`` (NaN where no row counts)."""
        return {name: {"final": self._finals[name].tolist(),
                       "rms": (np.sqrt(total / self._counts[name]) if self._counts[name] else
                               np.full(total.shape, np.nan)).tolist()}
                for name, total in self._sums.items()}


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
