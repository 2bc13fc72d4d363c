"""The paper's composite tracking controller tau = u_r + u_d (eq 17) on the WMR error system (15)-(16).

* ``controllers.wmr.tracking.TrackingLayer`` turns the sensed pose, velocity and wheel rates and the
  reference into zeta, kappa, E, Z (eqs 5-16) for a tracking point L ahead of M.
* u_r: the IRL actor-critic of ``controllers.irl`` (eqs 19-31) on zeta' = F(zeta) + G(zeta) u_r with
  the state-dependent input map G = [0; Z(zeta)] handed over each step.
* u_d: the nonlinear disturbance observer of ``controllers.observer`` (eqs 32-33, rho = l [0 I] zeta)
  with the compensation u_d = -Z^-1 d_hat (37) through the damped inverse of the tracking layer.

Both learner and observer are told the torque actually applied over the last step
(``sensed.applied_torque``, after the plant's saturation and this controller's own): the observer
the whole of it, the learner its u_r part, applied - u_d. The torque is saturated here, before the
plant, by scaling the vector (u_R, u_L) onto ``torque_limit``: per-wheel clipping would turn a
forward command into a turn (and the reverse), and it is what made runs through the singular
crossing fail (see docs/wmr_controllers.md).

Options where the paper is silent or inconsistent (defaults first; the reasons are in the doc):

* ``observer_model``: "lumped" -- the paper: the observer knows F(zeta) = [zeta2 - lam zeta1;
  E (zeta2 - lam zeta1)] and estimates all of the lumped d of (14), which contains the reference
  feed-forward, lam e' and kappa' nu; "known_terms" -- the completed form: every term of (14) that
  the nominal model and the reference determine (``TrackingLayer.model_disturbance`` with
  tau_d = 0) is moved into F, and the observer estimates only the rest (-Z tau_d, slip, model
  error). d_hat, logged, is the estimate of the whole lumped d in both cases.
* ``observer_input``: "full" (the applied torque) or "compensation_only" (eq (33) as printed,
  which cancels u_r; only with "lumped").
* ``learner_state_scale`` s0: the learner works on zeta / s0 with G / s0, Q and R / s0^2. The
  weights, the value and the control are the same as unscaled, but the regressor is s0^-2 larger:
  with zeta at millimetres the paper's normalised critic law (29) hardly moves (its step is
  ~ alpha1 |sigma|^2), and this rescales it without touching the law. 1 is the paper.
* ``learn_after``: a named frozen phase -- the learner integrates but its gains are zero before
  this time. 0 (no frozen phase) is the default and the paper.
* ``behaviour_input`` (not the paper's; the paper's actor drives from t = 0): until the supervisor
  hands over, u_r = -Z^-1 (c1 zeta1 + c2 zeta2) + probe drives, through the tracking layer's damped
  inverse of Z, while the learner evaluates and improves its own policy off-policy from the applied
  u_r (``controllers.irl``, ``controllers.supervision``). It uses only G = [0; Z] (which the actor
  needs anyway) and zeta1' = zeta2 - lambda zeta1: with c1 = 0 it damps zeta2 (zeta2' = -c2 zeta2 up
  to d and E), and zeta1 follows at rate lambda. From the paper's pose every rand(9) policy backs
  into a run whose data evaluate no policy at all (docs/wmr_controllers.md).
"""

from __future__ import annotations

import math
import struct
from collections import OrderedDict
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from controllers.basis import QuadraticBasis, full_error_basis, paper_basis
from controllers.interface import ReferenceSample, SensedSignals
from controllers.irl import (ACTOR_LAWS, BELLMAN_FORMS, CRITIC_LAWS, IMPROVEMENTS, ActorLaw, BellmanForm, CriticLaw,
                             Improvement, IRLActorCritic)
from controllers.observer import OBSERVER_INPUTS, DisturbanceObserver, ObserverInput
from controllers.probing import MultiSineProbe
from controllers.supervision import HandOverSupervisor
from controllers.wmr.tracking import (SINGULARITY_HANDLINGS, VELOCITY_SOURCES, NominalModel, SingularityHandling,
                                  TrackingLayer, VelocitySource)
from controllers.weights_io import WeightSet

ObserverModel = Literal["lumped", "known_terms"]
OBSERVER_MODELS = ("lumped", "known_terms")
ValueBasis = Literal["paper", "full"]
VALUE_BASES = ("paper", "full")
ProbeMode = Literal["per_wheel", "common_differential"]
PROBE_MODES = ("per_wheel", "common_differential")
# (u_R, u_L) = common + differential, common - differential: drive and turn as separate probe modes
_COMMON_DIFFERENTIAL = np.array([[1.0, 1.0], [1.0, -1.0]])

_DISTURBANCE_MAP = np.vstack((np.zeros((2, 2)), np.eye(2)))   # G_d = [0; I] of (16)


@dataclass(frozen=True)
class IrlDoSettings:
    """Every setting of the composite controller; section 4.1 of the paper where it gives one.

    Attributes
    ----------
    look_ahead : L [m], tracking point ahead of M (the paper: 0, singular at the goal).
    lam : lambda of zeta2 = e' + lambda e [1/s] (not given by the paper).
    window : T, the IRL interval [s] (not given).
    critic_law : "gradient" (the normalised law (29), the paper's) or "least_squares" (off-policy
        batch least squares over all recorded windows, ``controllers.least_squares``).
    critic_gain, actor_gain : alpha1 = 1.2, alpha2 = 10 (section 4.1). alpha1 is unused by
        "least_squares" except that 0 freezes the critic.
    actor_metric : F2 = 10 (section 4.1: F1 = F2 = 10 eye(9)).
    actor_law, bellman_form : see ``controllers.irl.IRLActorCritic``.
    state_cost, input_cost : Q = q I, R = r I of (19) (section 4.1: eye(4), eye(2)).
    learner_state_scale : s0 (module docstring), 1 = the paper.
    learning : False freezes the weights (critic and actor gains 0, no probe).
    learn_after : time before which the gains are zero (a named frozen phase) [s].
    forgetting_time : least_squares: time constant of the Gram's forgetting [s] (inf: all data).
    conditioning_gate : least_squares: smallest accepted lambda_min / lambda_max of the equilibrated
        normal matrix.
    positive_definite_check : least_squares: accept an evaluation only if its P is positive definite.
    improvement : least_squares: "policy_iteration" (W1 the evaluation of the actor, the default) or
        "value_iteration" (Bian & Jiang 2016; needs no positive-definite evaluation of the actor).
    value_iteration_step, value_iteration_sweeps : eps (0.1) and steps per window (100) of value iteration.
    behaviour_input : least_squares: a behaviour u_r = -Z^-1 (c1 zeta1 + c2 zeta2) (+ probe) drives
        until the supervisor hands over to the actor (module docstring); False: the actor drives from 0.
    behaviour_position_gain, behaviour_velocity_gain : c1 >= 0 [1/s], c2 > 0 [1/s]; defaults 0.5, 1.
        Measured from the paper's pose (docs/wmr_controllers.md): (0.5, 1) learns 8 of 8 seeds on both
        plants, turned round by 4.2 s, hand-over 17.6-28.6 s; (0, 1) learns 8 of 8 too but turns round
        later (4.6-19.8 s) and hands over at 18.4-44.2 s; c2 = 0.5 keeps backing up and (1, 2)
        saturates the torque and diverges (analytic, seeds 0-3); c2 = 2 with c1 <= 0.5 is untried.
    handover_windows, handover_actor_tolerance, handover_error, fallback_error : the supervisor's
        thresholds (``controllers.supervision.HandOverSupervisor``): hand over after N = 10 accepted
        windows over which W2 moved < 2% with P(W2) > 0 and |e| < 0.05 m; fall back at |e| > 0.3 m.
    value_basis : "paper" (the 9 terms of section 4.1, ``controllers.basis.paper_basis``) or "full"
        (all 10 quadratic terms, ``full_error_basis``): the added zeta1a*zeta1b does not change the
        actor but lets a least-squares critic hold the value of a coupled policy. W(0) is the
        paper's either way (its ones(9) / rand(9) on the paper's terms, 0 on the added one).
    probe_amplitude : RMS of the seeded multi-sine probe [N m] per wheel, or of its common mode with
        ``probe_mode = "common_differential"`` (0: none; the paper has none).
    probe_mode : "per_wheel" (an independent multi-sine per wheel) or "common_differential" (one for
        drive, u_R = u_L, and one for turn, u_R = -u_L).
    probe_differential_amplitude : RMS of the differential mode [N m] ("common_differential" only).
    probe_band : its angular-frequency band [rad/s].
    probe_stop : time the probe is switched off [s].
    disturbance_observer : False removes u_d (for the "observer off" comparison).
    observer_gain : l of rho = l [0 I] zeta [1/s] (not given).
    observer_model, observer_input : module docstring.
    singularity, det_threshold, damping, velocity_source : see ``controllers.wmr.tracking.TrackingLayer``.
    torque_limit : |tau| per wheel, enforced by scaling the torque vector [N m] (inf: none).
    """

    look_ahead: float = 0.3
    lam: float = 2.0
    window: float = 0.05
    critic_law: CriticLaw = "gradient"
    critic_gain: float = 1.2
    actor_gain: float = 10.0
    actor_metric: float = 10.0
    actor_law: ActorLaw = "pull_to_critic"
    bellman_form: BellmanForm = "consistent"
    state_cost: float = 1.0
    input_cost: float = 1.0
    learner_state_scale: float = 1.0
    learning: bool = True
    learn_after: float = 0.0
    forgetting_time: float = math.inf
    conditioning_gate: float = 1e-6
    positive_definite_check: bool = True
    improvement: Improvement = "policy_iteration"
    value_iteration_step: float = 0.1
    value_iteration_sweeps: int = 100
    behaviour_input: bool = False
    behaviour_position_gain: float = 0.5
    behaviour_velocity_gain: float = 1.0
    handover_windows: int = 10
    handover_actor_tolerance: float = 0.02
    handover_error: float = 0.05
    fallback_error: float = 0.3
    value_basis: ValueBasis = "paper"
    probe_amplitude: float = 0.0
    probe_mode: ProbeMode = "per_wheel"
    probe_differential_amplitude: float = 0.0
    probe_band: tuple[float, float] = (1.0, 10.0)
    probe_stop: float = math.inf
    disturbance_observer: bool = True
    observer_gain: float = 200.0
    observer_model: ObserverModel = "lumped"
    observer_input: ObserverInput = "full"
    singularity: SingularityHandling = "damped"
    det_threshold: float = 2e-3
    damping: float = 1e-4
    velocity_source: VelocitySource = "pose"
    torque_limit: float = 5.0

    def __post_init__(self) -> None:
        positive = ("window", "actor_metric", "state_cost", "input_cost", "learner_state_scale",
                    "observer_gain", "torque_limit", "det_threshold", "damping", "forgetting_time",
                    "value_iteration_step", "behaviour_velocity_gain", "handover_actor_tolerance", "handover_error",
                    "fallback_error")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and not math.isnan(value)):
                raise ValueError(f"IrlDoSettings.{name} = {value!r}: expected a positive number")
        for name in ("critic_gain", "actor_gain", "probe_amplitude", "probe_differential_amplitude", "learn_after",
                     "probe_stop", "behaviour_position_gain"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value >= 0):
                raise ValueError(f"IrlDoSettings.{name} = {value!r}: expected a number >= 0")
        for name in ("value_iteration_sweeps", "handover_windows"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"IrlDoSettings.{name} = {value!r}: expected an integer >= 1")
        if not self.handover_error < self.fallback_error:
            raise ValueError(f"IrlDoSettings.handover_error = {self.handover_error!r}: expected less than "
                             f"fallback_error = {self.fallback_error!r}")
        if self.critic_law != "least_squares" and (self.behaviour_input or self.improvement != "policy_iteration"):
            raise ValueError("IrlDoSettings.behaviour_input and improvement = 'value_iteration' need "
                             "critic_law = 'least_squares'")
        if not (isinstance(self.conditioning_gate, (int, float)) and 0.0 < self.conditioning_gate < 1.0):
            raise ValueError(f"IrlDoSettings.conditioning_gate = {self.conditioning_gate!r}: expected a ratio in (0, 1)")
        if self.critic_law == "least_squares" and (self.actor_law, self.bellman_form) != ("pull_to_critic", "consistent"):
            raise ValueError("IrlDoSettings.critic_law = 'least_squares' needs actor_law = 'pull_to_critic' and "
                             "bellman_form = 'consistent'")
        for name, allowed in (("critic_law", CRITIC_LAWS), ("improvement", IMPROVEMENTS),
                              ("probe_mode", PROBE_MODES), ("value_basis", VALUE_BASES),
                              ("actor_law", ACTOR_LAWS), ("bellman_form", BELLMAN_FORMS),
                              ("observer_model", OBSERVER_MODELS), ("observer_input", OBSERVER_INPUTS),
                              ("singularity", SINGULARITY_HANDLINGS), ("velocity_source", VELOCITY_SOURCES)):
            if getattr(self, name) not in allowed:
                raise ValueError(f"IrlDoSettings.{name} = {getattr(self, name)!r}: expected one of {allowed}")
        if self.observer_input == "compensation_only" and self.observer_model != "lumped":
            raise ValueError("IrlDoSettings.observer_input = 'compensation_only' is eq (33) as printed and "
                             "needs observer_model = 'lumped'")
        low, high = self.probe_band
        if not 0 < low <= high:
            raise ValueError(f"IrlDoSettings.probe_band = {self.probe_band!r}: expected 0 < low <= high [rad/s]")

    @property
    def frozen(self) -> bool:
        """True when nothing can move the weights: the controller then skips the learner."""
        return not self.learning or (self.critic_gain == 0.0 and self.actor_gain == 0.0 and self.probe_amplitude == 0.0
                                     and self.probe_differential_amplitude == 0.0)


def scaled_to_limit(right: float, left: float, limit: float) -> tuple[float, float]:
    """The (right, left) torque scaled so that neither wheel exceeds ``limit`` (unchanged if neither does).

    Unlike per-wheel clipping this keeps the direction, i.e. the ratio of drive to turn.
    """
    peak = max(abs(right), abs(left))
    if peak > limit:
        scale = limit / peak
        # min/max keep the larger entry at exactly +-limit despite the rounding of the product
        return min(max(right * scale, -limit), limit), min(max(left * scale, -limit), limit)
    return right, left


def scale_to_limit(torque: np.ndarray, limit: float) -> bool:
    """Scale the (right, left) torque vector in place so that neither wheel exceeds ``limit``.

    Returns whether it scaled (see ``scaled_to_limit``).
    """
    right, left = torque.tolist()
    if not max(abs(right), abs(left)) > limit:
        return False
    torque[:] = scaled_to_limit(right, left, limit)
    return True


def value_basis(settings: IrlDoSettings) -> QuadraticBasis:
    """The basis ``settings.value_basis`` names."""
    return paper_basis() if settings.value_basis == "paper" else full_error_basis()


def paper_settings(**changes) -> IrlDoSettings:
    """The controller as printed wherever the printed form can be computed: L = 0 (eq 5) with the
    plain inverse of kappa, the observer fed u_d only (33), the printed Bellman signs (25)-(29), the
    full actor law (31), section 4.1's gains. The torque limit stays the robot's (5 N m).

    With L = 0, kappa is singular at the goal: from the paper's pose the target passes the axle
    line at about 2 s and the run faults ("singular"). (With the consistent forms instead, the
    controller keeps the target 0.27 m or more away and never meets the line: RMS 0.8 m.)
    ``changes`` override fields.
    """
    printed = IrlDoSettings(look_ahead=0.0, singularity="none", observer_input="compensation_only",
                            bellman_form="printed", actor_law="paper_31")
    return replace(printed, **changes)


def learning_direct_settings(**changes) -> IrlDoSettings:
    """Online learning with the actor driving from t = 0 (docs/wmr_controllers.md, "Least-squares
    critic"): the off-policy least-squares critic over 0.2 s windows of the learner on zeta / 0.01,
    the actor pulled toward it at alpha2 F2 = 5 1/s, the observer on the known terms of (14) with
    l = 500, and a multi-sine probe in 1-10 rad/s with a common (drive) mode of 0.1 N m and a
    differential (turn) mode three times stronger, kept on: the lateral channel's input gain is
    2.75x weaker. It learns from a start on the curve; from the paper's pose 1 of 8 seeds (analytic)
    and 0 of 8 (MuJoCo) do: every rand(9) policy backs into a run whose data evaluate no policy.
    ``changes`` override fields.
    """
    study = IrlDoSettings(critic_law="least_squares", window=0.2, learner_state_scale=0.01, actor_gain=5.0,
                          actor_metric=1.0, observer_model="known_terms", observer_gain=500.0,
                          probe_amplitude=0.1, probe_mode="common_differential", probe_differential_amplitude=0.3,
                          probe_band=(1.0, 10.0), value_basis="full")
    return replace(study, **changes)


def learning_settings(**changes) -> IrlDoSettings:
    """Online learning from any start: ``learning_direct_settings`` with the behaviour input
    u_r = -Z^-1 (0.5 zeta1 + zeta2) driving until the supervisor hands over to the actor (module
    docstring; docs/wmr_controllers.md, "Learning from the paper's pose"). ``changes`` override fields.
    """
    return learning_direct_settings(behaviour_input=True, **changes)


def learning_gradient_settings(**changes) -> IrlDoSettings:
    """The learning configuration of the issue-4 study (docs/wmr_controllers.md), not the paper's:
    the learner on zeta / 0.01 with alpha1 = 1e4 (the normalised law (29) then moves at
    centimetre errors), the observer on the known terms of (14) with l = 500 (its lag otherwise
    biases the Bellman residual), and a 0.1 N m multi-sine probe in 1-10 rad/s kept on (learning
    stops when excitation stops). ``changes`` override fields.
    """
    study = IrlDoSettings(learner_state_scale=0.01, critic_gain=1e4, observer_model="known_terms",
                          observer_gain=500.0, probe_amplitude=0.1, probe_band=(1.0, 10.0))
    return replace(study, **changes)


class IrlDoController:
    """tau = u_r + u_d of eq (17) for the WMR (module docstring).

    Parameters
    ----------
    model : the nominal model (r, b, M, c_B).
    settings : ``IrlDoSettings``.
    critic_weights : W1(0); default the paper's ones(9) on the paper's terms (0 on any other).
    actor_weights : W2(0); default None: the paper's rand(9) on the paper's terms (0 on any
        other), drawn from the seed at each ``reset``.
    basis : the value basis; default ``settings.value_basis``.
    name : identifier for the runner and the logs.
    """

    def __init__(self, model: NominalModel, settings: IrlDoSettings = IrlDoSettings(),
                 critic_weights: np.ndarray | None = None, actor_weights: np.ndarray | None = None,
                 basis: QuadraticBasis | None = None, name: str = "irl_do"):
        if not isinstance(settings, IrlDoSettings):
            raise ValueError(f"settings = {settings!r}: expected an IrlDoSettings")
        self.settings = settings
        self.name = name
        self.tracking_offset = settings.look_ahead
        self.basis = value_basis(settings) if basis is None else basis
        if self.basis.n_states != 4:
            raise ValueError(f"basis: expected a basis in the 4 states of zeta, got {self.basis.n_states}")
        k = self.basis.n_terms
        # where the paper's 9 terms sit in this basis (all of it if it has none of their labels)
        labels = self.basis.labels
        paper_labels = paper_basis().labels
        self._paper_terms = ([labels.index(label) for label in paper_labels]
                             if set(paper_labels) <= set(labels) else list(range(k)))
        if critic_weights is None:
            critic_weights = np.zeros(k)
            critic_weights[self._paper_terms] = 1.0
        self._initial_critic = self._weights("critic_weights", critic_weights)
        self._initial_actor = None if actor_weights is None else self._weights("actor_weights", actor_weights)
        s = settings
        self.layer = TrackingLayer(model, look_ahead=s.look_ahead, lam=s.lam, det_threshold=s.det_threshold,
                                   damping=s.damping, singularity=s.singularity, velocity_source=s.velocity_source)
        s0 = s.learner_state_scale
        self._s0_inv = 1.0 / s0
        # What the library reads each call, as views of two buffers that __call__ fills with one
        # struct write each (measured: 0.16 us, against 0.74 us for the element writes): the
        # observer's F (with the known terms of d), G = [0; Z] and beta = -Z^-1 (damped); the
        # learner's zeta / s0, G / s0 and the u_r part of the torque applied over the last step.
        self._observer_inputs = np.zeros(16)
        self._observer_f = self._observer_inputs[:4]
        self._observer_g = self._observer_inputs[4:12].reshape(4, 2)
        self._beta = self._observer_inputs[12:].reshape(2, 2)
        self._learner_inputs = np.zeros(14)
        self._x = self._learner_inputs[:4]
        self._learner_g = self._learner_inputs[4:12].reshape(4, 2)
        self._u_r_applied = self._learner_inputs[12:]
        self._observer_memory, self._learner_memory = memoryview(self._observer_inputs), memoryview(self._learner_inputs)
        self._pack_observer_inputs = struct.Struct("16d").pack_into
        self._pack_learner_inputs = struct.Struct("14d").pack_into
        probe = None
        if s.learning and s.probe_mode == "common_differential" and (s.probe_amplitude > 0.0 or
                                                                       s.probe_differential_amplitude > 0.0):
            probe = MultiSineProbe(2, (s.probe_amplitude, s.probe_differential_amplitude), frequency_band=s.probe_band,
                                   stop_time=s.probe_stop, mixing=_COMMON_DIFFERENTIAL)
        elif s.learning and s.probe_amplitude > 0.0:
            probe = MultiSineProbe(2, s.probe_amplitude, frequency_band=s.probe_band, stop_time=s.probe_stop)
        self.supervisor = None
        behaviour = None
        if s.behaviour_input and s.learning:
            behaviour = self._behaviour_input
            self._behaviour_out = np.zeros(2)
            self.supervisor = HandOverSupervisor(self._tracking_error, s.handover_windows, s.handover_actor_tolerance,
                                                 s.handover_error, s.fallback_error)
        self.learner = IRLActorCritic(
            self.basis, self._learner_input_matrix, s.state_cost * np.eye(4), s.input_cost / s0**2 * np.eye(2),
            s.window, s.critic_gain if s.learning else 0.0, s.actor_gain if s.learning else 0.0,
            self._initial_critic, actor_law=s.actor_law, actor_metric=s.actor_metric,
            bellman_form=s.bellman_form, probe=probe, critic_law=s.critic_law, forgetting_time=s.forgetting_time,
            conditioning_gate=s.conditioning_gate, positive_definite_check=s.positive_definite_check,
            improvement=s.improvement, value_iteration_step=s.value_iteration_step,
            value_iteration_sweeps=s.value_iteration_sweeps, behaviour=behaviour, supervisor=self.supervisor)
        self._gains = (self.learner.critic_gain, self.learner.actor_gain)
        self.observer = None
        if s.disturbance_observer:
            self.observer = DisturbanceObserver(
                self._observer_drift, self._observer_input_matrix, _DISTURBANCE_MAP, _DISTURBANCE_MAP.T,
                s.observer_gain, observer_input=s.observer_input, compensation_gain=self._compensation_gain)
        self._fast_frozen = s.frozen and isinstance(self.basis, QuadraticBasis)
        self._known_terms = s.observer_model == "known_terms"
        # d_hat, u_r, u_d, the learner's probe and tau (the last five signals of ``signal_sizes``)
        # as views of one block, written once per call and copied once into the signal row (the
        # probe's slot has no attribute here: it is the learner's ``probe_signal``)
        self._outputs = np.zeros(10)
        self.d_hat, self.u_r, self.u_d, _, self.torque = (self._outputs[i:i + 2] for i in range(0, 10, 2))
        self._outputs_memory = memoryview(self._outputs)
        self._pack_outputs = struct.Struct("10d").pack_into
        self.fault: str | None = None
        self.signal_sizes: dict[str, int] = OrderedDict((
            ("zeta", 4), ("e_p", 2), ("kappa_det", 1), ("near_singular_steps", 1),
            ("critic_weights", k), ("actor_weights", k), ("bellman_residual", 1),
            ("d_hat", 2), ("u_r", 2), ("u_d", 2), ("probe", 2), ("torque", 2)))
        self._least_squares = s.critic_law == "least_squares" and not self._fast_frozen
        if self._least_squares:
            self.signal_sizes.update(critic_conditioning=2, critic_gate=1, critic_evaluations=2)
        if self.supervisor is not None and not self._fast_frozen:
            # mode: 0 behaviour, 1 learned, 2 fallback (controllers.supervision.MODES)
            self.signal_sizes.update(mode=1, handover_time=1, fallback_count=1)
        self.reset(0)

    # -- callables handed to the library: they return buffers refreshed by __call__ ------------
    def _learner_input_matrix(self, x: np.ndarray) -> np.ndarray:
        return self._learner_g

    def _observer_input_matrix(self, x: np.ndarray) -> np.ndarray:
        return self._observer_g

    def _observer_drift(self, x: np.ndarray) -> np.ndarray:
        return self._observer_f

    def _compensation_gain(self, x: np.ndarray) -> np.ndarray:
        return self._beta

    def _behaviour_input(self, x: np.ndarray) -> np.ndarray:
        """u_r = -Z^-1 (c1 zeta1 + c2 zeta2), Z^-1 the tracking layer's damped inverse (module docstring)."""
        values, s = self.layer.values, self.settings
        c1, c2 = s.behaviour_position_gain, s.behaviour_velocity_gain
        z1, z2, z3, z4 = values[0:4]
        zi11, zi12, zi21, zi22 = values[22:26]
        g1, g2 = c1 * z1 + c2 * z3, c1 * z2 + c2 * z4
        out = self._behaviour_out
        out[0] = -(zi11 * g1 + zi12 * g2)
        out[1] = -(zi21 * g1 + zi22 * g2)
        return out

    def _tracking_error(self, x: np.ndarray) -> float:
        """|e| [m] from the learner's x = zeta / s0 (the supervisor's bounds are in metres)."""
        return self.settings.learner_state_scale * math.hypot(x[0], x[1])

    def _weights(self, name: str, value) -> np.ndarray:
        weights = np.array(value, dtype=float).reshape(-1)
        if weights.shape != (self.basis.n_terms,) or not np.all(np.isfinite(weights)):
            raise ValueError(f"{name}: expected {self.basis.n_terms} finite weights, got shape {np.shape(value)}")
        return weights

    def reset(self, seed: int) -> None:
        """Restore W1(0), W2(0) (the paper's rand(9) drawn from ``seed`` unless given), clear the
        observer, the learner's record and the counters; the probe is redrawn from ``seed``."""
        rng = np.random.default_rng(seed)
        actor = self._initial_actor
        if actor is None:
            actor = np.zeros(self.basis.n_terms)
            actor[self._paper_terms] = rng.random(len(self._paper_terms))
        self.learner.reset(seed)
        self.learner.actor_weights[:] = actor
        self.learner.critic_gain, self.learner.actor_gain = self._gains
        self._learning_on = self.settings.learn_after <= 0.0
        if not self._learning_on:
            self.learner.critic_gain = self.learner.actor_gain = 0.0
        self._frozen_policy = self._policy_rows(actor) if self._fast_frozen else None
        if self.observer is not None:
            self.observer.reset()
        self.layer.reset()
        self.fault = None
        self._t_prev: float | None = None
        self._outputs.fill(0.0)
        self._ud_then = (0.0, 0.0)  # u_d of the last call as floats (what the u_r channel did not get)
        self._bellman = math.nan if self._fast_frozen else 0.0

    def _policy_rows(self, actor: np.ndarray) -> tuple[float, ...]:
        """The frozen actor (30) for a quadratic basis: u_r = -R^-1 Z^T (P[2:] zeta), P from W2."""
        rows = self.basis.weights_to_matrix(actor)[2:] / self.settings.input_cost
        return tuple(rows.reshape(-1).tolist())

    def __call__(self, t: float, sensed: SensedSignals, reference: ReferenceSample) -> np.ndarray:
        """Wheel torques (right, left) [N m] for the period starting at ``t``."""
        layer = self.layer
        layer.update(sensed.pose, sensed.velocity, sensed.wheel_rate, reference.position, reference.velocity)
        if layer.fault is not None:
            # The paper's plain inverse met det(kappa) = 0: stop acting, let the runner end the run.
            self.fault = layer.fault
            self.torque.fill(0.0)
            return self.torque
        h = None if self._t_prev is None else t - self._t_prev
        if h is not None and not h > 0.0:
            raise ValueError(f"t = {t!r}: expected a time after the previous call ({self._t_prev!r})")
        s = self.settings
        zeta, values = layer.zeta, layer.values
        z1, z2, z3, z4 = values[0:4]
        z11, z12, z21, z22 = values[18:22]
        applied = sensed.applied_torque
        d1 = d2 = ud_r = ud_l = 0.0

        # u_d: observer (32)-(33) and compensation (37).
        if self.observer is not None:
            lam = s.lam
            e11, e12, e21, e22 = values[26:30]
            ed1, ed2 = z3 - lam * z1, z4 - lam * z2              # e' = zeta2 - lambda zeta1
            known1 = known2 = 0.0
            if self._known_terms:
                known1, known2 = layer.model_disturbance_of(*reference.acceleration.tolist(), 0.0, 0.0)
            zi11, zi12, zi21, zi22 = values[22:26]
            self._pack_observer_inputs(
                self._observer_memory, 0,
                ed1, ed2, e11 * ed1 + e12 * ed2 + known1, e21 * ed1 + e22 * ed2 + known2,  # F of (16), + known d
                0.0, 0.0, 0.0, 0.0, z11, z12, z21, z22,                                    # G = [0; Z]
                -zi11, -zi12, -zi21, -zi22)                                                # beta of (36)
            # advance: zeta and the buffers are this controller's, the applied torque the plant's (2,)
            d1, d2 = self.observer.advance(zeta, applied, h).tolist()
            d1 += known1
            d2 += known2
            ud_r = -(zi11 * d1 + zi12 * d2)
            ud_l = -(zi21 * d1 + zi22 * d2)

        # u_r: actor (30), learning (29), (31) from the u_r part of the applied torque.
        if self._fast_frozen:
            p = self._frozen_policy
            g1 = p[0] * z1 + p[1] * z2 + p[2] * z3 + p[3] * z4
            g2 = p[4] * z1 + p[5] * z2 + p[6] * z3 + p[7] * z4
            ur_r = -(z11 * g1 + z21 * g2)
            ur_l = -(z12 * g1 + z22 * g2)
        else:
            if not self._learning_on and t >= s.learn_after:
                self._learning_on = True
                self.learner.critic_gain, self.learner.actor_gain = self._gains
            s0_inv = self._s0_inv
            # What reached the u_r channel last step: the applied torque minus the u_d then.
            applied_r, applied_l = applied.tolist()
            ud_r_then, ud_l_then = self._ud_then
            self._pack_learner_inputs(
                self._learner_memory, 0,
                z1 * s0_inv, z2 * s0_inv, z3 * s0_inv, z4 * s0_inv,                            # zeta / s0
                0.0, 0.0, 0.0, 0.0, z11 * s0_inv, z12 * s0_inv, z21 * s0_inv, z22 * s0_inv,    # G / s0
                applied_r - ud_r_then, applied_l - ud_l_then)                                   # u_r applied
            command = self.learner.advance(self._x, self._u_r_applied, h)
            ur_r, ur_l = command.tolist()
            self._bellman = self.learner.bellman_residual

        tau_r, tau_l = ur_r + ud_r, ur_l + ud_l
        if not (math.isfinite(tau_r) and math.isfinite(tau_l)):
            self.fault = "non_finite"
            tau_r = tau_l = 0.0
        else:
            tau_r, tau_l = scaled_to_limit(tau_r, tau_l, s.torque_limit)
        probe_r, probe_l = self.learner.probe_signal.tolist()
        self._pack_outputs(self._outputs_memory, 0, d1, d2, ur_r, ur_l, ud_r, ud_l, probe_r, probe_l, tau_r, tau_l)
        self._ud_then = (ud_r, ud_l)
        self._t_prev = t
        return self.torque

    def weight_set(self) -> WeightSet:
        """The current W1, W2 with the basis labels and L, lambda (for ``controllers.weights_io``)."""
        return WeightSet(self.learner.critic_weights.copy(), self.learner.actor_weights.copy(), self.basis.labels,
                         {"look_ahead": self.settings.look_ahead, "lam": self.settings.lam})

    def write_signals(self, out: np.ndarray) -> None:
        """Write the signals of ``signal_sizes`` (concatenated, in order) into ``out``."""
        layer, learner = self.layer, self.learner
        k = self.basis.n_terms
        out[0:6] = layer.zeta_and_e
        out[6] = layer.kappa_det
        out[7] = layer.near_singular_steps
        out[8:8 + 2 * k] = learner.weights       # W1 then W2
        i = 8 + 2 * k
        out[i] = self._bellman
        out[i + 1:i + 11] = self._outputs     # d_hat, u_r, u_d, probe, torque
        if self._least_squares:
            learner.write_least_squares_signals(out[i + 11:])
        if "mode" in self.signal_sizes:
            supervisor = self.supervisor
            out[i + 16:i + 19] = supervisor.mode, supervisor.handover_time, supervisor.fallback_count

