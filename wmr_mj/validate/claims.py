"""The paper's claims, the runs and metrics that test them, their thresholds, and the verdict rule.

Every claim is quoted with its section or equation number. It is tested on each plant by the runs
of its ``as_printed`` tests (the paper's controller and model as printed) and, where those miss, by
its ``changes`` in order, each naming what had to change (the first whose tests all pass gives the
verdict). Runs are named by scenario and metrics by name (``wmr_mj.validate.evidence.METRICS``), and
the thresholds are declared here only, so whatever the scenarios and controllers become is judged
as it is at run time. The verdict is computed by ``verdict`` from the measured values, never written
by hand; ``wmr_mj.validate.page.audit_document`` recomputes it from a ``claims.json``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

HOLDS = "holds"
HOLDS_CHANGED = "holds with a stated change"
DOES_NOT_HOLD = "does not hold"
UNTESTABLE = "cannot be tested here"
VERDICTS = (HOLDS, HOLDS_CHANGED, DOES_NOT_HOLD, UNTESTABLE)

PLANTS = ("mujoco", "analytic")
AUDIT = "audit"  # not a scenario: the model audit of ``wmr_mj.audit`` (MuJoCo against eqs (2)-(4))

# ------------------------------------------------------------------ the thresholds (one place)

ALMOST_ZERO_ERROR = 0.01     # [m] RMS of the tracked point over the last half: "almost zero" read as 1 cm (issue 4's target)
STABLE_MAX_ERROR = 0.10      # [m] largest error over the last half of a run that "follows the set trajectory"
WITHOUT_OBSERVER_ERROR = 0.10  # [m] RMS the same run reaches without the observer: the compensation is what tracks
GOOD_ESTIMATE = 0.10         # RMS(d_hat - d) / RMS(d) over the last half (the observer's acceptance test's 10 %)
SETTLED = 0.01               # largest relative change of W1, W2 over the last 10 s of the run
LEARNED = 0.05               # relative change of W1 or W2 from t = 0 to the end: "in the learning process" first (4.2)
NEAR_OPTIMAL = 0.10          # actor weights' relative distance to the LQR solution (paper_curve_learning's bound)
MODEL_DRIFT = 0.01           # [m] open-loop gap to MuJoCo after 5 s (wmr_mj.audit's tolerance)
SEED_SHARE = 0.75            # a claim made for W2(0) = rand(9) must hold on at least 3 of 4 draws
EVERY_SEED = 1.0             # stability must hold on every draw


@dataclass(frozen=True)
class Run:
    """A scenario (by name) with field overrides; ``seeds``: run once per seed 0..N-1 (``--seeds N``).

    ``reduced_duration``: the reduced form (CI) may stop the run there, because the metric the
    claim reads is decided before it (e.g. the printed controller's divergence at about 2 s).
    """

    scenario: str
    overrides: tuple[tuple[str, object], ...] = ()
    seeds: bool = False
    reduced_duration: float | None = None

    @property
    def key(self) -> str:
        sets = "".join(f" --set {name}={value}" for name, value in self.overrides)
        return self.scenario + sets


@dataclass(frozen=True)
class Criterion:
    """``metric`` of ``run`` compared (``op``: "<=" or ">=") with ``threshold``; of a seed study, at
    least the share ``share`` of the seeds must pass. A NaN (a run that ended first) never passes."""

    run: Run
    metric: str
    op: str
    threshold: float
    share: float = EVERY_SEED

    def value_passes(self, value: float) -> bool:
        if value is None or not math.isfinite(value):
            return False
        return value <= self.threshold if self.op == "<=" else value >= self.threshold

    def passes(self, values: Sequence[float]) -> bool:
        if not values:
            return False
        return sum(self.value_passes(v) for v in values) >= self.share * len(values) - 1e-9


@dataclass(frozen=True)
class Change:
    """What had to change for the claim to be tested again, and the tests of the changed form."""

    name: str
    tests: tuple[Criterion, ...]


@dataclass(frozen=True)
class Claim:
    """One statement of the paper; ``untestable``: plant -> why that plant cannot test it."""

    id: str
    where: str
    quote: str
    as_printed: tuple[Criterion, ...]
    changes: tuple[Change, ...] = ()
    untestable: Mapping[str, str] = field(default_factory=dict)

    def tests(self) -> list[Criterion]:
        return [*self.as_printed, *(t for change in self.changes for t in change.tests)]


@dataclass(frozen=True)
class Verdict:
    """A claim's verdict on one plant: the word, the change it needed ("" if none) and why untestable."""

    verdict: str
    change: str = ""
    reason: str = ""


Values = Mapping[tuple[str, str], Sequence[float]]  # (run key, metric) -> one value per seed (or one)


def verdict(claim: Claim, plant: str, values: Values) -> Verdict:
    """The verdict of ``claim`` on ``plant`` from the measured ``values`` of that plant."""
    if plant in claim.untestable:
        return Verdict(UNTESTABLE, reason=claim.untestable[plant])
    if not claim.tests():
        return Verdict(UNTESTABLE, reason="no run tests it")

    def all_pass(tests: Sequence[Criterion]) -> bool:
        return all(t.passes(values.get((t.run.key, t.metric), ())) for t in tests)

    if all_pass(claim.as_printed):
        return Verdict(HOLDS)
    for change in claim.changes:
        if all_pass(change.tests):
            return Verdict(HOLDS_CHANGED, change=change.name)
    return Verdict(DOES_NOT_HOLD)


def runs(claims: Sequence[Claim]) -> list[Run]:
    """Every distinct run the claims need, in catalogue order."""
    seen: dict[str, Run] = {}
    for claim in claims:
        for test in claim.tests():
            seen.setdefault(test.run.key, test.run)
    return list(seen.values())


# ------------------------------------------------------------------ the runs

PRINTED = Run("paper_curve", reduced_duration=5.0)  # section 4 verbatim; it is singular at about 2 s
# the printed laws, the goal moved off the axle line and the inverse damped near it; errors over the last half
LOOKAHEAD_ONLY = Run("paper_curve", (("controller.look_ahead", 0.3), ("controller.singularity", "damped"),
                                     ("expect.after", 30.0)))
COMPLETED_LQR = Run("paper_curve_lookahead")
WITHOUT_OBSERVER = Run("paper_curve_lookahead", (("controller.disturbance_observer", False),))
OBSERVER_AS_33 = Run("paper_curve_lookahead", (("controller.observer_input", "compensation_only"),))
GRADIENT = Run("paper_curve_learning_gradient", seeds=True)
LEAST_SQUARES = Run("paper_curve_learning", seeds=True)  # the testbed's learner (preset learning)
DIRECT = Run("paper_curve_learning", (("controller.preset", "learning_direct"),), seeds=True)
LEARNING_UNDER_SLIP = (Run("paper_curve_learning_friction_05"), Run("paper_curve_learning_friction_03"),
                       Run("paper_curve_learning_ice_patch"))
MISMATCH = Run("model_mismatch")
SLIP_CASES = (Run("ice_patch"), Run("asymmetric_friction"), Run("low_friction"))

LOOKAHEAD = "look-ahead point L = 0.3 m and the damped inverse of kappa near the axle line (the printed laws otherwise)"
CONSISTENT = "look-ahead L = 0.3 m and the consistent forms of (24)-(33), with the paper's gradient critic law (29)"
DIRECT_LEARNER = ("look-ahead L = 0.3 m, the consistent forms, and the least-squares critic with the actor driving "
                  "from t = 0 (preset learning_direct)")
LEARNER = ("look-ahead L = 0.3 m, the consistent forms, and the testbed's learner: the least-squares critic "
           "evaluating off-policy while the behaviour input -Z^-1 (0.5 zeta1 + zeta2) drives, then a supervised hand-over (preset learning)")
FROZEN = "look-ahead L = 0.3 m, the consistent forms, the weights frozen at the LQR solution (no learning)"
NO_SLIP = "the analytic plant has no slip in these scenarios (the paper's own model): only MuJoCo's contact slips"
MODEL_ITSELF = "the analytic plant is the model of eqs (1)-(4) itself: only MuJoCo can test it"


def _lower(run: Run, metric: str, threshold: float, share: float = EVERY_SEED) -> Criterion:
    return Criterion(run, metric, "<=", threshold, share)


def _learned(run: Run, share: float = EVERY_SEED) -> Criterion:
    return Criterion(run, "weight_travel", ">=", LEARNED, share)


def _completed(run: Run) -> Criterion:
    return Criterion(run, "completed", ">=", 1.0)


# ------------------------------------------------------------------ the claims

CLAIMS: tuple[Claim, ...] = (
    Claim("model", "section 2, eqs (1)-(4), Table 1",
          "the kinetic and dynamic equations of the WMR (M, B, Q, C, G of eq (4)) with the parameters of Table 1",
          (_lower(Run(AUDIT), "printed_model_drift", MODEL_DRIFT),),
          (Change("the derived m11 (mW r^2, not 2 mW r^2) and B with the factor a (docs/plants.md)",
                  (_lower(Run(AUDIT), "derived_model_drift", MODEL_DRIFT),)),),
          {"analytic": MODEL_ITSELF}),
    Claim("state_model", "section 2, eqs (5)-(16)",
          "the error model zeta' = F(zeta) + G_u tau + G_d d with Z = kappa M^-1 and nu = kappa^-1 (...) (13), on which the controller acts",
          (_completed(PRINTED),),
          (Change(LOOKAHEAD, (_completed(LOOKAHEAD_ONLY),)),
           Change(FROZEN, (_completed(COMPLETED_LQR),)))),
    Claim("tracking", "section 4.2, Fig. 3",
          "the WMR tracking the reference trajectory, tracking error is almost zero for all variables",
          (_lower(PRINTED, "rms_error", ALMOST_ZERO_ERROR),),
          (Change(LOOKAHEAD, (_lower(LOOKAHEAD_ONLY, "rms_error", ALMOST_ZERO_ERROR),)),
           Change(CONSISTENT, (_lower(GRADIENT, "rms_error", ALMOST_ZERO_ERROR, SEED_SHARE),)),
           Change(DIRECT_LEARNER, (_lower(DIRECT, "rms_error", ALMOST_ZERO_ERROR, SEED_SHARE),)),
           Change(LEARNER, (_lower(LEAST_SQUARES, "rms_error", ALMOST_ZERO_ERROR, SEED_SHARE),)),
           Change(FROZEN, (_lower(COMPLETED_LQR, "rms_error", ALMOST_ZERO_ERROR),)))),
    Claim("weights_converge", "section 4.2, Figs. 5-6",
          "at first, the two neural networks, Critic NN and Actor NN, are in the learning process ... after this "
          "period of time, the weights of the two neural networks converge",
          (_completed(PRINTED), _lower(PRINTED, "weight_settling", SETTLED),
                                     _learned(PRINTED)),
          (Change(LOOKAHEAD, (_completed(LOOKAHEAD_ONLY), _lower(LOOKAHEAD_ONLY, "weight_settling", SETTLED),
                                     _learned(LOOKAHEAD_ONLY))),
           Change(CONSISTENT, (_completed(GRADIENT), _lower(GRADIENT, "weight_settling", SETTLED, SEED_SHARE),
                                     _learned(GRADIENT, SEED_SHARE))),
           Change(DIRECT_LEARNER, (_completed(DIRECT), _lower(DIRECT, "weight_settling", SETTLED, SEED_SHARE),
                                   _learned(DIRECT, SEED_SHARE))),
           Change(LEARNER, (_completed(LEAST_SQUARES), _lower(LEAST_SQUARES, "weight_settling", SETTLED, SEED_SHARE),
                                     _learned(LEAST_SQUARES, SEED_SHARE))))),
    Claim("optimal", "section 4.2; eqs (24)-(31); section 5",
          "the controller designed for WMR approximates and converges to optimal tracking quality "
          "(section 5: parameter tuning algorithms ... learn the optimal control solution online)",
          (_lower(PRINTED, "weight_distance", NEAR_OPTIMAL),),
          (Change(LOOKAHEAD, (_lower(LOOKAHEAD_ONLY, "weight_distance", NEAR_OPTIMAL),)),
           Change(CONSISTENT, (_lower(GRADIENT, "weight_distance", NEAR_OPTIMAL, SEED_SHARE),)),
           Change(DIRECT_LEARNER, (_lower(DIRECT, "weight_distance", NEAR_OPTIMAL, SEED_SHARE),)),
           Change(LEARNER, (_lower(LEAST_SQUARES, "weight_distance", NEAR_OPTIMAL, SEED_SHARE),)))),
    Claim("stability", "section 5",
          "parameter tuning algorithms have been proposed to learn the optimal control solution online "
          "while ensuring system stability",
          (_completed(PRINTED), _lower(PRINTED, "max_error", STABLE_MAX_ERROR)),
          (Change(LOOKAHEAD, (_completed(LOOKAHEAD_ONLY), _lower(LOOKAHEAD_ONLY, "max_error", STABLE_MAX_ERROR))),
           Change(CONSISTENT, (_completed(GRADIENT), _lower(GRADIENT, "max_error", STABLE_MAX_ERROR))),
           Change(DIRECT_LEARNER, (_completed(DIRECT), _lower(DIRECT, "max_error", STABLE_MAX_ERROR))),
           Change(LEARNER, (_completed(LEAST_SQUARES), _lower(LEAST_SQUARES, "max_error", STABLE_MAX_ERROR))))),
    Claim("learning_under_slip", "abstract; section 5",
          "an Integral Reinforcement Learning (IRL) method combined with a disturbance observer to design a robust "
          "adaptive optimal controller ... wheel slippage of the WMR [is] estimated by the DO and compensated for",
          (_lower(PRINTED, "weight_distance", NEAR_OPTIMAL),),
          (Change(LEARNER + "; from the paper's pose on friction 0.5, 0.3 and through a 0.02 ice band",
                  tuple(t for run in LEARNING_UNDER_SLIP
                        for t in (_completed(run), _lower(run, "weight_distance", NEAR_OPTIMAL)))),)),
    Claim("estimation", "section 5; eqs (32)-(33)",
          "the disturbance estimation results are of good quality ... the turbulence estimation error [is] small",
          (_lower(PRINTED, "observer_error", GOOD_ESTIMATE),),
          (Change("look-ahead L = 0.3 m, LQR weights, the observer fed u_d only as (33) prints",
                  (_lower(OBSERVER_AS_33, "observer_error", GOOD_ESTIMATE),)),
           Change(FROZEN + ", the observer fed the whole applied torque",
                  (_lower(COMPLETED_LQR, "observer_error", GOOD_ESTIMATE),)))),
    Claim("compensation", "abstract; eqs (17), (34)-(37)",
          "external disturbances ... are estimated by the Disturbance Observer (DO) and compensated for by "
          "the disturbance compensation controller",
          (_lower(PRINTED, "rms_error", ALMOST_ZERO_ERROR),),
          (Change(FROZEN + "; without the observer the same run misses by 10 cm or more",
                  (_lower(COMPLETED_LQR, "rms_error", ALMOST_ZERO_ERROR),
                   Criterion(WITHOUT_OBSERVER, "rms_error", ">=", WITHOUT_OBSERVER_ERROR))),)),
    Claim("slip", "abstract; section 2 (slip mu_R, mu_L, delta in eqs (1)-(4))",
          "wheel slippage of the WMR [is] estimated by the DO and compensated for",
          (_lower(PRINTED, "rms_error", ALMOST_ZERO_ERROR),),
          (Change(FROZEN + "; on a 0.02 ice band, a 0.1 tyre and friction 0.2",
                  tuple(_lower(run, "rms_error", ALMOST_ZERO_ERROR) for run in SLIP_CASES)),),
          {"analytic": NO_SLIP}),
    Claim("uncertain_model", "title; abstract; section 1",
          "a robust adaptive optimal controller ... for the WMR system with an uncertain nonlinear model",
          (_lower(PRINTED, "rms_error", ALMOST_ZERO_ERROR),),
          (Change(FROZEN + "; the controller's model the printed M and B, the plant the true robot",
                  (_lower(MISMATCH, "rms_error", ALMOST_ZERO_ERROR),)),)),
    Claim("actor_law", "section 4.1; eq (31)",
          "F1 = F2 = 10 eye(length(W1)) in the actor law W2' = -alpha2 (F2 W2 - F1 dphi^T W1) - ...",
          (), (),
          {plant: "as printed, F1 dphi^T W1 is a 9x9 matrix times a scalar and F2 W2 - F1 dphi^T W1 is not "
                  "defined; the paper preset runs the Vamvoudakis-Lewis form, tested under 'optimal'" for plant in PLANTS}),
)
