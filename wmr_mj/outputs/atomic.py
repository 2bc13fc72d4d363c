"""Write output files whole or not at all: a temporary name in the target folder, then a rename."""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import stat
import tempfile
from pathlib import Path
from typing import Iterator

# mkstemp creates files 0600; outputs get what an ordinary open() would give. Read once: setting
# the umask to read it is process-wide and would race with other threads later.
_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_paths(*targets: str | Path) -> Iterator[list[Path]]:
    """Yield temporary paths beside ``targets``; when the body succeeds, rename each onto its target.

    The renames happen together after the body, so files written together (a recording and its
    summary) are replaced together. If the body raises, the temporary files are removed and the
    targets are left as they were. Each file is fsynced before its rename and its folder after.
    """
    temps: list[Path] = []
    try:
        for target in map(Path, targets):
            target.parent.mkdir(parents=True, exist_ok=True)
            fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
            os.close(fd)
            os.chmod(name, 0o666 & ~_UMASK)
            temps.append(Path(name))
        yield temps
        for target in map(Path, targets):
            _refuse_special(target)
        for tmp, target in zip(temps, map(Path, targets)):
            with open(tmp, "rb+") as handle:
                os.fsync(handle.fileno())
            os.replace(tmp, target)
            _fsync_folder(target.parent)
    finally:
        for tmp in temps:
            tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """``atomic_paths`` for one file."""
    with atomic_paths(target) as (tmp,):
        yield tmp


@contextlib.contextmanager
def atomic_folder(target: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside ``target`` to fill; when the body succeeds, its files take
    their places in ``target``: the folder is renamed onto it when ``target`` does not exist yet, else
    each file is renamed into it (the files of an earlier report it holds are replaced, others kept).

    If the body raises, the temporary folder and the folders created for it are removed and
    ``target`` is left as it was: a report is never half written.
    """
    target = Path(target)
    created = [folder for folder in reversed(target.parents) if not folder.exists()]
    target.parent.mkdir(parents=True, exist_ok=True)
    temporary = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    try:
        yield temporary
        if not target.exists():
            os.replace(temporary, target)
        else:
            for path in sorted(temporary.rglob("*"), key=lambda p: (p.name == "index.html", str(p))):
                if path.is_file():
                    destination = target / path.relative_to(temporary)
                    destination.parent.mkdir(parents=True, exist_ok=True)
                    _refuse_special(destination)
                    os.replace(path, destination)
        _fsync_folder(target.parent)
        created = []
    finally:
        shutil.rmtree(temporary, ignore_errors=True)
        for folder in reversed(created):
            with contextlib.suppress(OSError):
                folder.rmdir()


def _refuse_special(target: Path) -> None:
    """Never rename over a folder, FIFO, device or socket (the outputs were checked; this closes the race)."""
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return
    if not stat.S_ISREG(mode):
        raise IsADirectoryError(errno.EISDIR, "not a regular file, left as it is", str(target))


def _fsync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_text(target: str | Path, text: str) -> Path:
    """Atomically write ``text`` to ``target``."""
    with atomic_path(target) as tmp:
        tmp.write_text(text)
    return Path(target)
