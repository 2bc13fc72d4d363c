"""Output files checked before a run starts: every file one invocation will write, all at once.

``check_outputs`` is the helper every subcommand that writes files calls before its first
simulation step (``run``, ``check --out-dir``, and ``sweep`` / ``report`` alike): it returns one
error line per problem, and an empty list when every file can be written. Then
``make_folders`` creates the missing folders, and the files are written atomically
(``wmr_mj.outputs.atomic``).
"""

from __future__ import annotations

import errno
import os
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from wmr_mj.checks.limits import file_kind

# atomic_paths writes ".NAME.<8 random>.tmp" beside NAME: the name must leave room for that.
TEMPORARY_NAME_EXTRA = len("..") + 8 + len(".tmp")


@dataclass(frozen=True)
class Output:
    """One file an invocation will write.

    Attributes
    ----------
    label : how the user named it, e.g. ``--out`` or ``circle: controller.save_weights (mujoco)``.
    path : the file.
    """

    label: str
    path: Path


def check_outputs(outputs: Sequence[Output], recording: bool = False, inputs: Sequence[Output] = ()) -> list[str]:
    """One line ``LABEL PATH: problem (expected ...)`` per output that could not be written.

    Checked: the name can be encoded for the file system as UTF-8 text and leaves room for the
    temporary name; the path resolves (no link loop, no part of it a file); the target is absent
    or a regular file (never a folder, FIFO, device or socket, also behind a link); the nearest
    existing folder is writable (and, when the folder exists, a temporary file can really be
    created there); no two outputs name the same file, and none names one of the ``inputs`` (the
    files the invocation reads: a run never writes over its scenario). With ``recording``, also
    that Rerun logging is not switched off in the environment. Nothing is created or changed.
    """
    problems: list[str] = []
    seen: dict[tuple, Output] = {}
    read = {_identity(source.path): source for source in inputs}
    for output in outputs:
        line = _problem(output.path)
        if line:
            problems.append(f"{output.label} {_shown(output.path)}: {line}")
            continue
        key = _identity(output.path)
        if key in read:
            source = read[key]
            problems.append(f"{output.label} {_shown(output.path)}: the same file as {source.label} "
                            f"{_shown(source.path)}, which it reads (expected another file: an input is never "
                            "written over; e.g. --out-dir DIR)")
        elif key in seen:
            first = seen[key]
            problems.append(f"{output.label} {_shown(output.path)}: the same file as {first.label} {_shown(first.path)} "
                            "(expected two different files: every output of one invocation needs its own)")
        else:
            seen[key] = output
    if recording and not _rerun_enabled():
        problems.append(f"RERUN={os.environ.get('RERUN')}: Rerun logging is switched off in the environment, so no "
                        "recording could be written (expected RERUN unset, or --no-rrd)")
    return problems


def _shown(path: Path) -> str:
    """``path`` as printable text, whatever bytes (as ``\\xff``) or lone surrogates its name holds."""
    try:
        return os.fsencode(path).decode("utf-8", "backslashreplace")
    except UnicodeError:
        return str(path).encode("utf-8", "backslashreplace").decode("utf-8")


def make_folders(outputs: Sequence[Output]) -> None:
    """Create the missing folders of checked ``outputs``."""
    for output in outputs:
        output.path.parent.mkdir(parents=True, exist_ok=True)


def _problem(path: Path) -> str | None:
    try:
        encoded = os.fsencode(path)
    except UnicodeError:
        return "the name cannot be encoded for the file system (expected a name of ordinary characters)"
    if b"\0" in encoded:
        return "the name holds a NUL character (expected an ordinary file name)"
    try:
        str(path).encode("utf-8")
    except UnicodeError:  # bytes that are not UTF-8 (read from the command line as surrogates)
        return "the name is not valid UTF-8 text (expected a name of ordinary characters)"
    try:
        resolved = path.resolve()
    except (RuntimeError, OSError) as err:  # a link loop
        return f"cannot be resolved ({getattr(err, 'strerror', None) or err}; expected a path without a link loop)"
    folder = _existing_folder(resolved)
    if isinstance(folder, str):
        return folder
    name_max = _name_max(folder)
    if len(os.fsencode(resolved.name)) + TEMPORARY_NAME_EXTRA > name_max:
        return (f"the file name is longer than {name_max - TEMPORARY_NAME_EXTRA} bytes (expected a shorter name: "
                "the temporary file beside it needs the rest)")
    if any(len(os.fsencode(part)) > name_max for part in resolved.parts):
        return f"a folder name is longer than {name_max} bytes (expected shorter names)"
    try:
        info = os.stat(resolved)
    except FileNotFoundError:
        info = None
    except OSError as err:
        return f"cannot be examined ({err.strerror}; expected a file that can be replaced)"
    if info is not None and not stat.S_ISREG(info.st_mode):
        return f"is {file_kind(info.st_mode)} (expected a regular file to replace, or a new name)"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{folder} is not a writable folder (expected somewhere files can be written)"
    if folder == resolved.parent:
        return _probe(folder, resolved.name)
    return None


def _existing_folder(resolved: Path) -> Path | str:
    """The nearest existing ancestor of ``resolved``; a message if a part of the path is not a folder."""
    folder = resolved.parent
    while True:
        try:
            info = os.stat(folder)
        except FileNotFoundError:
            if folder == folder.parent:
                return "no part of the path exists (expected an existing folder above it)"
            folder = folder.parent
            continue
        except OSError as err:
            return f"{folder} cannot be examined ({err.strerror}; expected a folder)"
        if not stat.S_ISDIR(info.st_mode):
            return f"{folder} is {file_kind(info.st_mode)} (expected a folder there)"
        return folder


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _probe(folder: Path, name: str) -> str | None:
    """Create (and remove) a temporary file as ``atomic_paths`` will: what the checks above cannot see."""
    try:
        fd, temporary = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        if err.errno == errno.ENAMETOOLONG:
            return "the file name is too long for this file system (expected a shorter name)"
        return f"no file can be created in {folder} ({err.strerror}; expected a writable folder)"
    os.close(fd)
    os.unlink(temporary)
    return None


def _identity(path: Path) -> tuple:
    """What makes two outputs the same file: the resolved path, and the inode for existing files (hard links)."""
    resolved = path.resolve()
    try:
        info = os.stat(resolved)
        return ("inode", info.st_dev, info.st_ino)
    except OSError:
        return ("path", str(resolved))


def _rerun_enabled() -> bool:
    import rerun as rr

    return rr.RecordingStream("wmr-mj-output-check").is_enabled()
