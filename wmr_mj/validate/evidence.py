"""Running what the claims catalogue names and measuring its metrics by name, per plant and seed.

A run is a shipped scenario with overrides (``wmr_mj.validate.claims.Run``), read and checked by
``wmr_mj.run.prepare.prepared`` and run by ``wmr_mj.run.experiment.run_scenario`` (nothing is
written: a scenario's ``save_weights`` is not honoured here). ``audit`` is the model audit of
``wmr_mj.audit``. Metrics are the run's ``Metrics`` fields, plus those ``METRICS`` computes from its
rows; an error metric of a run that did not complete is NaN (it has no steady state to judge).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from wmr_mj.run.experiment import run_scenario
from wmr_mj.run.metrics import Metrics
from wmr_mj.run.prepare import prepared
from wmr_mj.run import signals
from wmr_mj.run.result import COMPLETED, INTERRUPTED, Result
from wmr_mj.validate.claims import AUDIT, Run

SETTLING_WINDOW = 10.0  # [s] the weights' change over the last SETTLING_WINDOW of a run ("weight_settling")
NAN = float("nan")


def _completed(result: Result, measured: Metrics) -> float:
    return 1.0 if result.status == COMPLETED else 0.0


def _steady(name: str) -> Callable[[Result, Metrics], float]:
    """A ``Metrics`` field, NaN unless the run completed."""
    def metric(result: Result, measured: Metrics) -> float:
        return float(getattr(measured, name)) if result.status == COMPLETED else NAN
    return metric


def _window(result: Result, after: float) -> np.ndarray:
    return result.time >= after - 0.5 * result.dt * result.stride


def observer_error(result: Result, measured: Metrics) -> float:
    """RMS(d_hat - d) / RMS(d) over [after, end] of the kept rows, d the true lumped d of (14)
    (``wmr_mj.run.experiment.TrueLumpedDisturbance``); NaN without an observer or a completed run."""
    if result.status != COMPLETED or "d_hat" not in result.signals or "d_true" not in result.signals:
        return NAN
    rows = _window(result, measured.after)
    estimate, truth = result.signals["d_hat"][rows], result.signals["d_true"][rows]
    finite = np.all(np.isfinite(estimate), axis=1) & np.all(np.isfinite(truth), axis=1)
    if not finite.any():
        return NAN
    scale = np.sqrt(np.mean(truth[finite] ** 2))
    return float(np.sqrt(np.mean((estimate[finite] - truth[finite]) ** 2)) / scale) if scale > 0 else NAN


def _weights(result: Result) -> list[tuple[np.ndarray, np.ndarray]] | None:
    """(time, rows) of the finite rows of the critic and the actor weights; None without them."""
    if "actor_weights" not in result.signals:
        return None
    networks = []
    for name in ("critic_weights", "actor_weights"):
        weights = result.signals[name]
        finite = np.all(np.isfinite(weights), axis=1)
        if finite.sum() < 2:
            return None
        networks.append((result.time[finite], weights[finite]))
    return networks


def _relative_change(later: np.ndarray, earlier: np.ndarray, scale: np.ndarray) -> float:
    return float(np.linalg.norm(later - earlier) / max(np.linalg.norm(scale), 1e-9))


def weight_settling(result: Result, measured: Metrics) -> float:
    """The largest relative change of the critic and the actor weights over the last
    ``SETTLING_WINDOW`` of a completed run, ``|W(end) - W(end - window)| / max(|W(end)|, 1e-9)``."""
    networks = _weights(result)
    if result.status != COMPLETED or networks is None:
        return NAN
    return max(_relative_change(w[-1], w[t >= t[-1] - SETTLING_WINDOW][0], w[-1]) for t, w in networks)


def weight_travel(result: Result, measured: Metrics) -> float:
    """How far the weights moved: the larger of ``|W(end) - W(0)| / max(|W(0)|, 1e-9)`` for the critic
    and the actor (a run whose weights never move has "converged" without learning)."""
    networks = _weights(result)
    if networks is None:
        return NAN
    return max(_relative_change(w[-1], w[0], w[0]) for _, w in networks)


METRICS: dict[str, Callable[[Result, Metrics], float]] = {
    "completed": _completed,
    "rms_error": _steady("rms_error"),
    "max_error": _steady("max_error"),
    "weight_distance": _steady("weight_distance"),
    "observer_error": observer_error,
    "weight_settling": weight_settling,
    "weight_travel": weight_travel,
}
AUDIT_METRICS = ("printed_model_drift", "derived_model_drift")


class Interrupted(Exception):
    """Ctrl-C or SIGTERM during a run: the validation stops and writes nothing (half the evidence is none)."""


@dataclass
class Measured:
    """What the runs gave: ``values[(run key, metric)][plant]`` one value per seed, ``seeds`` the
    seeds of each run key, ``results[run key][plant]`` the first seed's ``Result`` of the runs
    asked to be kept, and the wall time of each run key [s]."""

    values: dict[tuple[str, str], dict[str, list[float]]] = field(default_factory=dict)
    seeds: dict[str, list[int | None]] = field(default_factory=dict)
    results: dict[str, dict[str, Result]] = field(default_factory=dict)
    wall: dict[str, float] = field(default_factory=dict)

    def for_plant(self, plant: str) -> dict[tuple[str, str], list[float]]:
        return {key: by_plant[plant] for key, by_plant in self.values.items() if plant in by_plant}


def _audit(measured: Measured, run: Run, plants: Sequence[str]) -> None:
    from wmr_mj import audit

    measured.seeds[run.key] = [None]
    if "mujoco" not in plants:
        return  # it compares MuJoCo with the model: nothing to measure on the analytic plant alone
    report = audit.audit_report()
    for variant in ("printed", "derived"):
        measured.values[(run.key, f"{variant}_model_drift")] = {"mujoco": [report.drift[variant].final]}


def collect(needed: Sequence[Run], metrics_of: Callable[[Run], set[str]], plants: Sequence[str], seeds: int,
            reduced: bool = False, keep: Sequence[str] = (),
            progress: Callable[[str], None] | None = None) -> Measured:
    """Run each of ``needed`` on ``plants`` and measure ``metrics_of(run)``.

    Parameters
    ----------
    needed : the runs; a seed study (``Run.seeds``) runs with seed 0..``seeds``-1, any other with the
        scenario's own seed.
    metrics_of : the metric names to measure of a run.
    plants : the plants to run on (those of the scenario among them).
    seeds : seeds of a seed study.
    reduced : stop runs at their ``reduced_duration`` (the reduced form of CI).
    keep : run keys whose first-seed ``Result`` is kept (for the figures).
    progress : called with one line per run as it starts.
    """
    measured = Measured()
    for run in needed:
        started = time.perf_counter()
        if run.scenario == AUDIT:
            if progress:
                progress(f"{run.key}")
            _audit(measured, run, plants)
            measured.wall[run.key] = time.perf_counter() - started
            continue
        overrides = dict(run.overrides)
        if reduced and run.reduced_duration is not None:
            overrides["duration"] = run.reduced_duration
        chosen = list(range(seeds)) if run.seeds else [None]
        measured.seeds[run.key] = chosen
        for seed in chosen:
            if progress:
                progress(run.key + ("" if seed is None else f" --set seed={seed}"))
            scenario = prepared(run.scenario, {**overrides, **({} if seed is None else {"seed": seed})}, plants,
                                recording=False)
            outcome = run_scenario(scenario, plants=[p for p in plants if p in scenario.plants])
            if signals.pending() or any(r.status == INTERRUPTED for r in outcome.results.values()):
                raise Interrupted(run.key)
            for plant, result in outcome.results.items():
                if plant not in plants:
                    continue  # the MuJoCo run an analytic replay needed
                for name in metrics_of(run):
                    value = METRICS[name](result, outcome.metrics[plant])
                    measured.values.setdefault((run.key, name), {}).setdefault(plant, []).append(value)
                if run.key in keep and seed in (None, 0):
                    measured.results.setdefault(run.key, {})[plant] = result
        measured.wall[run.key] = time.perf_counter() - started
    return measured
