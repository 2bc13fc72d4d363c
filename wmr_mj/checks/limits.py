"""What a scenario may be before anything is built from it: input-file limits, YAML structure limits,
and the documented finite range of every numeric field.

The checks here run on the text and on the plain data, before any dataclass, plant, noise grid or
controller exists, so that a value which parses but would crash or allocate without bound (a scale
of 1e-200, a duration of 400 nines, a list nested 1000 deep) is one error line naming the field.

- Files: a scenario is read only if it is a regular file (never a device, FIFO or folder, also
  behind a link) and at most ``MAX_FILE_BYTES`` long.
- YAML: at most ``MAX_DEPTH`` levels of nesting, ``MAX_ITEMS`` entries in a list or mapping,
  ``MAX_SCALAR_CHARS`` characters in a value; no anchors or aliases (a few aliases can expand to
  an exponential amount of data). Floats are read as JSON and Python print them (``5e-05``,
  ``1e+3``, ``1.0e9``), which YAML 1.1 would read as strings, so that a summary's resolved
  scenario reads back as the same numbers.
- Numbers: every numeric field has a range in ``RANGES`` (field paths as ``wmr-mj schema`` prints
  them, with ``expect.mujoco.*`` and ``expect.analytic.*`` sharing ``expect.*``); a number in a
  field without an entry must lie in ``FALLBACK_RANGE``. These are the bounds of what the testbed
  runs safely; each section's own checks (e.g. a mass > 0) still apply inside them. Infinity, where
  a field accepts it (``probe_stop: .inf``), is left to the field's own check.
"""

from __future__ import annotations

import math
import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml

MAX_FILE_BYTES = 256 * 1024  # shipped scenarios are 1-3 KB
MAX_DEPTH = 12
MAX_ITEMS = 1000
MAX_SCALAR_CHARS = 10_000
# The longest run: MAX_STEPS of the largest dt (wmr_mj.run.runner); the memory budget decides the rest.
LONGEST_RUN = 2.0e4

# field path -> (lowest, highest) accepted value. "[]" stands for any list index.
RANGES: dict[str, tuple[float, float]] = {
    "duration": (1e-5, LONGEST_RUN),
    "dt": (1e-5, 0.01),
    "control_period": (1, 10_000),
    "seed": (0, 2**32 - 1),
    **{f"robot.table1.{name}": (1e-4, 1e4) for name in
       ("m_platform", "i_platform", "m_wheel", "i_wheel_spin", "i_wheel_diameter")},
    "robot.table1.half_track": (1e-3, 10.0),
    "robot.table1.wheel_radius": (1e-3, 10.0),
    "robot.table1.com_offset": (-10.0, 10.0),
    "terrain.floor_friction": (0.0, 100.0),
    "terrain.wheel_friction[]": (0.0, 100.0),
    "terrain.patches[].x_range[]": (-1e5, 1e5),
    "terrain.patches[].y_range[]": (-1e5, 1e5),
    "terrain.patches[].friction": (0.0, 100.0),
    "terrain.slope.angle": (-1.5708, 1.5708),
    "terrain.slope.downhill_heading": (-100.0, 100.0),
    "torque_limit": (1e-6, 1e4),
    "initial_pose[]": (-1e5, 1e5),
    "limits.max_position_error": (1e-6, 1e6),
    "limits.max_saturation_time": (1e-6, LONGEST_RUN),
    "expect.after": (0.0, LONGEST_RUN),
    **{f"expect.{name}": (0.0, 1e6) for name in ("rms_error", "max_error", "min_rms_error", "max_gap_to_mujoco")},
    "expect.max_saturated_fraction": (0.0, 1.0),
    "expect.max_torque": (0.0, 1e6),
    "expect.cost": (0.0, 1e15),
    "expect.diverges.between[]": (0.0, LONGEST_RUN),
    "trajectory.speed": (-100.0, 100.0),
    "trajectory.amplitude": (-1e4, 1e4),
    "trajectory.frequency": (-1e3, 1e3),
    "trajectory.slope": (-1e3, 1e3),
    "trajectory.offset": (-1e5, 1e5),
    "trajectory.start[]": (-1e5, 1e5),
    "trajectory.heading": (-100.0, 100.0),
    "trajectory.center[]": (-1e5, 1e5),
    "trajectory.radius": (1e-3, 1e5),
    "trajectory.phase": (-100.0, 100.0),
    "trajectory.half_length": (1e-3, 1e5),
    "trajectory.half_width": (1e-3, 1e5),
    "trajectory.period": (1e-3, 1e6),
    "disturbance.value[]": (-1e4, 1e4),
    "disturbance.bias": (-1e4, 1e4),
    "disturbance.amplitude": (-1e4, 1e4),
    "disturbance.frequency": (-1e4, 1e4),
    "disturbance.start": (-LONGEST_RUN, LONGEST_RUN),
    "disturbance.std": (0.0, 1e4),
    "disturbance.correlation_time": (1e-5, 1e6),
    "disturbance.grid_step": (1e-4, 100.0),  # the noise grid holds duration / grid_step samples
    "controller.look_ahead": (0.0, 100.0),
    "controller.lam": (1e-6, 1e6),
    "controller.window": (1e-6, 1e4),
    "controller.critic_gain": (0.0, 1e8),
    "controller.actor_gain": (0.0, 1e8),
    "controller.actor_metric": (1e-9, 1e9),
    "controller.state_cost": (1e-9, 1e9),
    "controller.input_cost": (1e-9, 1e9),
    "controller.learner_state_scale": (1e-6, 1e6),
    "controller.learn_after": (0.0, LONGEST_RUN),
    "controller.probe_amplitude": (0.0, 1e4),
    "controller.probe_band[]": (1e-6, 1e6),
    "controller.probe_stop": (0.0, LONGEST_RUN),
    "controller.observer_gain": (0.0, 1e8),
    "controller.det_threshold": (0.0, 1e3),
    "controller.damping": (0.0, 1e6),
    **{f"controller.{name}": (0.0, 1e6) for name in ("k_x", "k_y", "k_theta", "k_p", "k_i")},
    **{f"slip.{wheel}.{name}": bounds for wheel in ("right", "left", "lateral")
       for name, bounds in (("mean", (-100.0, 100.0)), ("amplitude", (-100.0, 100.0)),
                            ("frequency", (-1e4, 1e4)), ("phase", (-100.0, 100.0)))},
    "sensing.encoders.counts_per_revolution": (1, 2**31),
    "sensing.encoders.rate_window": (1e-5, 100.0),
    "sensing.gyro.noise_density": (0.0, 100.0),
    "sensing.gyro.bias": (-100.0, 100.0),
    "sensing.gyro.bias_random_walk": (0.0, 100.0),
    "sensing.fixes.rate": (1e-3, 1e4),
    "sensing.fixes.position_noise": (0.0, 1e3),
    "sensing.fixes.heading_noise": (0.0, 100.0),
    "sensing.fixes.latency": (0.0, 100.0),
    "sensing.fixes.dropouts[][]": (-LONGEST_RUN, LONGEST_RUN),
    **{f"sensing.ekf.{name}": (0.0, 100.0) for name in
       ("distance_noise", "lateral_noise", "heading_noise", "initial_position_std", "initial_heading_std")},
    "actuation.torque_lag": (0.0, 100.0),
    "actuation.command_delay": (0, 10_000),
    "controller.forgetting_time": (1e-6, LONGEST_RUN),
    "controller.conditioning_gate": (0.0, 1.0),
    "controller.probe_differential_amplitude": (0.0, 1e4),
    "controller.value_iteration_step": (1e-9, 1e3),
    "controller.value_iteration_sweeps": (1, 1_000_000),
    "controller.behaviour_position_gain": (0.0, 1e4),
    "controller.behaviour_velocity_gain": (1e-9, 1e4),
    "controller.handover_windows": (1, 1_000_000),
    "controller.handover_actor_tolerance": (1e-9, 1e3),
    "controller.handover_error": (1e-9, 1e4),
    "controller.fallback_error": (1e-9, 1e4),
    **{f"expect.{name}": (0.0, 1e6) for name in ("max_weight_distance", "max_weight_distance_to_fixed_point",
                                                  "estimation_rms_error", "max_drift_per_metre", "min_drift_per_metre")},
    "gym.look_ahead": (0.0, 100.0),
    "gym.torque_weight": (0.0, 1e6),
    "slip.creep_speed": (1e-6, 100.0),
    "slip.caster_ahead": (-100.0, 100.0),
    "payload.mass": (0.0, 1e4),
    "payload.time": (0.0, LONGEST_RUN),
    "payload.position[]": (-100.0, 100.0),
    "payload.yaw_inertia": (0.0, 1e4),
    "recording.series_rate": (1e-3, 1e6),
    "recording.frame_rate": (1e-3, 1e4),
}
FALLBACK_RANGE = (-1e9, 1e9)

# YAML 1.2 / JSON floats that YAML 1.1 reads as strings: an exponent without a dot or without a sign.
_FLOAT = re.compile(r"^[-+]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][-+]?[0-9]+)$")


class ScenarioLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that also reads ``5e-05``, ``1e+3``, ``1.0e9`` as floats (nothing else changes)."""


ScenarioLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))


class InputError(ValueError):
    """Input that breaks a limit; ``where`` is the field path or a ``line N`` / ``(file)`` location."""

    def __init__(self, where: str, message: str):
        super().__init__(f"{where}: {message}")
        self.where, self.message = where, message


def read_text(path: Path) -> str:
    """The UTF-8 text of scenario file ``path``, read only if it is a regular file of at most ``MAX_FILE_BYTES``.

    Raises
    ------
    InputError
        At ``(file)`` for anything else (missing, unreadable, a device, FIFO or folder, too long, not UTF-8).
    """
    try:
        info = os.stat(path)  # follows links: a link to /dev/zero is a device
        if not stat.S_ISREG(info.st_mode):
            raise InputError("(file)", f"is {file_kind(info.st_mode)} (expected a regular YAML file)")
        # O_NONBLOCK: should the path become a FIFO after the stat, opening it does not wait for a writer.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except OSError as err:
        raise InputError("(file)", f"cannot read ({err.strerror or err}; expected a readable YAML file)") from None
    with os.fdopen(fd, "rb") as handle:
        if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
            raise InputError("(file)", "is not a regular file (expected a regular YAML file)")
        raw = handle.read(MAX_FILE_BYTES + 1)
    if len(raw) > MAX_FILE_BYTES:
        raise InputError("(file)", f"longer than {MAX_FILE_BYTES} bytes (expected a scenario file of a few KB)")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError("(file)", "not UTF-8 text (expected a YAML file)") from None


def file_kind(mode: int) -> str:
    """Words for a file type: 'a folder', 'a FIFO', 'a character device', ..."""
    for test, words in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                        (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a regular file")):
        if test(mode):
            return words
    return "not a regular file"


def parse_yaml(text: str) -> tuple[Any, list[tuple[int, str]]]:
    """Plain data of YAML ``text`` and the (line, key) of every mapping key given twice.

    The structure is checked on the event stream first (no recursion, nothing constructed), so a
    deep or wide document is refused before PyYAML's recursive composer sees it.

    Raises
    ------
    InputError
        At ``line N`` for a structure beyond the limits.
    yaml.YAMLError
        For text that is not YAML.
    """
    _check_structure(text)
    loader = ScenarioLoader(text)
    try:
        node = loader.get_single_node()
        data = loader.construct_document(node) if node is not None else None
    finally:
        loader.dispose()
    return data, _repeated_keys(node)


def _check_structure(text: str) -> None:
    depth, counts = 0, []
    for event in yaml.parse(text, Loader=ScenarioLoader):
        line = f"line {event.start_mark.line + 1}"
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent, yaml.ScalarEvent, yaml.AliasEvent)):
            if counts:
                counts[-1] += 1
                if counts[-1] > MAX_ITEMS * 2:  # a mapping counts its keys and values
                    raise InputError(line, f"more than {MAX_ITEMS} entries in one list or mapping (expected fewer)")
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None):
            raise InputError(line, "YAML anchors and aliases are not accepted (expected each value written out)")
        if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            depth += 1
            counts.append(0 if isinstance(event, yaml.MappingStartEvent) else MAX_ITEMS)
            if depth > MAX_DEPTH:
                raise InputError(line, f"nested more than {MAX_DEPTH} levels deep (expected a scenario's few levels)")
        elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1
            counts.pop()
        elif isinstance(event, yaml.ScalarEvent) and len(event.value) > MAX_SCALAR_CHARS:
            raise InputError(line, f"a value longer than {MAX_SCALAR_CHARS} characters (expected a shorter value)")


def _repeated_keys(root: yaml.Node | None) -> list[tuple[int, str]]:
    repeated: list[tuple[int, str]] = []
    stack = [root] if root is not None else []
    while stack:
        node = stack.pop()
        if isinstance(node, yaml.MappingNode):
            seen: set[str] = set()
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode):
                    if key.value in seen:
                        repeated.append((key.start_mark.line + 1, key.value))
                    seen.add(key.value)
                stack.append(value)
        elif isinstance(node, yaml.SequenceNode):
            stack.extend(node.value)
    return sorted(repeated)


def range_key(path: str) -> str:
    """The ``RANGES`` key of a field path: list indices as ``[]``, per-plant bounds as the shared ones."""
    key = re.sub(r"\[\d+\]", "[]", path)
    return re.sub(r"^expect\.(mujoco|analytic)\.", "expect.", key)


def range_of(path: str) -> tuple[float, float]:
    """The accepted range of the number at field ``path``."""
    return RANGES.get(range_key(path), FALLBACK_RANGE)


def range_problems(data: Any, path: str = "") -> list[tuple[str, str]]:
    """(field path, message) for every finite number in plain ``data`` outside its range (nothing is built)."""
    problems: list[tuple[str, str]] = []
    stack = [(path, data)]
    while stack:
        where, value = stack.pop()
        if isinstance(value, dict):
            stack.extend((f"{where}.{k}" if where else str(k), v) for k, v in value.items())
        elif isinstance(value, list):
            stack.extend((f"{where}[{i}]", v) for i, v in enumerate(value))
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            if isinstance(value, float) and not math.isfinite(value):
                continue  # NaN and infinity: the field's own check says whether it accepts them
            low, high = range_of(where)
            if not low <= value <= high:
                shown = number_text(value) if abs(value) < 1e300 else "a number with more than 300 digits"
                problems.append((where, f"got {shown} (expected a number in [{number_text(low)}, {number_text(high)}])"))
    return sorted(problems)


def number_text(value: float) -> str:
    """A number as the range messages and table print it: an integer in full, a float in 6 digits."""
    return str(value) if isinstance(value, int) else f"{value:.6g}"


def without(data: dict, paths: list[str]) -> dict:
    """A copy of mapping ``data`` without the keys at field ``paths`` (a list item takes its whole list)."""
    copy = dict(data)
    for path in paths:
        keys = path.split("[")[0].split(".")
        node = copy
        for key in keys[:-1]:
            child = node.get(key)
            if not isinstance(child, dict):
                break
            node[key] = node = dict(child)
        else:
            node.pop(keys[-1], None)
    return copy


def range_table() -> str:
    """Markdown table of ``RANGES`` (the reference in docs/run_contract.md)."""
    rows = ["| field | lowest | highest |", "|---|---|---|"]
    rows += [f"| `{key}` | {number_text(low)} | {number_text(high)} |" for key, (low, high) in RANGES.items()]
    rows.append(f"| any other number | {number_text(FALLBACK_RANGE[0])} | {number_text(FALLBACK_RANGE[1])} |")
    return "\n".join(rows)
