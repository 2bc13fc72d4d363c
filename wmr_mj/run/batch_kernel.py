"""The per-step row copies and divergence screens of ``BatchLoop.steps`` as compiled kernels (issue 20).

``BatchLoop.steps`` records each physics step of N cells into their buffer rows and screens each
cell's divergence criteria; in numpy that is a score of calls a step on (N, ...) arrays, whose cost per
call, not per cell, set the loop's pace (~0.13x a bare ``mj_step`` per robot-step at N = 64). The three
kernels below do the same copies and screens cell by cell in one compiled call each
(``controllers.compiled``: no fastmath, libm's functions), one each side of the controller's call and
one after the plant's step. A kernel decides nothing: it writes the same rows as the numpy path and
marks the cells whose criteria need a look (``BatchLoop`` decides those in Python, as the single run
does), so the rows and every cell's status, cause and time are the numpy path's bit for bit
(``tests/test_batch_loop_kernel.py`` holds the two equal).
"""

from __future__ import annotations

import math

from controllers import compiled


def _record_observation(buffer, j, values, samples, groups, reference, reference_start, observed, offset, ended,
                        screen, n_steps, k, gap, marked) -> int:
    """Each cell's observation ``values[i]`` (its first ``observed`` columns) and its group's reference
    sample ``samples[groups[i]]`` (into ``reference[i]`` too) into its row ``buffer[i, j]``, the row's
    other columns NaN; for each running cell (not ``ended``) the tracked point's gap to its target into ``gap[i]``
    (``runner.ClosedLoop.steps``: r - p - offset (cos theta, sin theta)) and ``marked[i]`` where the gap's
    libm norm exceeds ``screen[i]`` (or is not finite) or the cell ends at step ``k``. Returns the count
    of marked cells."""
    count = 0
    width = buffer.shape[2]
    for i in range(buffer.shape[0]):
        row = buffer[i, j]
        for c in range(observed):
            row[c] = values[i, c]
        for c in range(observed, width):
            row[c] = math.nan
        sample = samples[groups[i]]
        for c in range(6):
            reference[i, c] = sample[c]
            row[reference_start + c] = sample[c]
        marked[i] = False
        if ended[i]:
            continue
        theta = values[i, 2]
        gap_x = (sample[0] - values[i, 0]) - offset[i] * math.cos(theta)
        gap_y = (sample[1] - values[i, 1]) - offset[i] * math.sin(theta)
        gap[i, 0], gap[i, 1] = gap_x, gap_y
        norm = math.hypot(gap_x, gap_y)
        if not norm <= screen[i] or n_steps[i] == k:
            marked[i] = True
            count += 1
    return count


def _record_command(buffer, j, tau, command, ended, control, command_start, signal_start, signal_stop,
                    marked) -> int:
    """The command of a step into its rows ``buffer[:, j]``: at a control instant (``control``) each
    running cell's ``command[i]`` into ``tau[i]``, ``marked[i]`` where one of its torques is not finite;
    between them the signals columns [``signal_start``, ``signal_stop``) held from row j - 1. Then every
    cell's ``tau[i]`` at ``command_start``. Returns the count of marked cells."""
    count = 0
    for i in range(buffer.shape[0]):
        row = buffer[i, j]
        marked[i] = False
        if control:
            if not ended[i]:
                right, left = command[i, 0], command[i, 1]
                tau[i, 0], tau[i, 1] = right, left
                if not (math.isfinite(right) and math.isfinite(left)):
                    marked[i] = True
                    count += 1
        else:
            for c in range(signal_start, signal_stop):
                row[c] = buffer[i, j - 1, c]
        row[command_start], row[command_start + 1] = tau[i, 0], tau[i, 1]
    return count


def _count_saturation(values, applied_start, at_limit, ended, saturated_steps, saturation_limit, marked) -> int:
    """After a step, each running cell's count of consecutive steps with a torque at its limit
    (``abs(applied) >= at_limit[i]``, ``runner.ClosedLoop.steps``), reset by a step below it;
    ``marked[i]`` where the count exceeds ``saturation_limit[i]``. Returns the count of marked cells."""
    count = 0
    for i in range(values.shape[0]):
        marked[i] = False
        if ended[i]:
            continue
        if abs(values[i, applied_start]) >= at_limit[i] or abs(values[i, applied_start + 1]) >= at_limit[i]:
            saturated_steps[i] += 1
            if saturated_steps[i] > saturation_limit[i]:
                marked[i] = True
                count += 1
        else:
            saturated_steps[i] = 0
    return count


record_observation = compiled.kernel(_record_observation)
record_command = compiled.kernel(_record_command)
count_saturation = compiled.kernel(_count_saturation)
