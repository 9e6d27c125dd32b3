"""Safe output files: one atomic write, an exclusive lock, and an up-front writability check.

- :func:`atomic_write`: write to a uniquely named temporary file in the target's folder, then rename it
  onto the target. Readers see the old file or the new one, never half of one; two writers of the same
  target never share a temporary file (the last rename wins, each file is whole).
- :func:`exclusive_lock`: a context manager holding ``<path>.lock`` (``<dir>/.lock`` for a folder) with
  ``fcntl.flock``. A second holder fails at once with one line naming the first (pid, host, command,
  start time). The kernel drops a flock when its process dies, even by SIGKILL, so the lock file a
  killed run leaves behind is stale by construction and the next run takes it over (and says so).
- :func:`check_writable`: before any work starts, make sure an output path can be written (its folder
  exists or can be made, is a folder, accepts a new file; the path itself is not a folder).

Every failure is one :class:`~repho_ros.errors.InputError` naming the path.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import socket
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from repho_ros.errors import InputError


def _os_problem(exc: OSError) -> str:
    """An OSError as a short phrase without the path (the InputError names it)."""
    return {
        errno.EACCES: "permission denied",
        errno.EPERM: "permission denied",
        errno.EROFS: "read-only file system",
        errno.ENOTDIR: "a parent is a file, not a folder",
        errno.ENOSPC: "no space left on the device",
        errno.EISDIR: "is a folder",
        errno.EDQUOT: "disk quota exceeded",
    }.get(exc.errno, exc.strerror or str(exc))


def atomic_write(path: str | os.PathLike, data: bytes | str | Callable[[Path], object]) -> Path:
    """Write ``path`` atomically and return it.

    Args:
        path: the target file; its folder is created if missing.
        data: the file's bytes or text, or ``writer(tmp_path)`` that writes the file at ``tmp_path``
            (for libraries that take a file name: ``np.savez``, ``torch.save``, ``joblib.dump``). The
            temporary name keeps the target's suffix, so a writer that appends one (``np.savez``
            appends ``.npz``) finds it already there.
    Raises:
        InputError: the folder cannot be made or written (the temporary file is removed).
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp_name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=f".tmp{path.suffix}")
    except OSError as exc:
        raise InputError(path, f"cannot write: {_os_problem(exc)}") from None
    tmp = Path(tmp_name)
    try:
        if callable(data):
            os.close(fd)
            data(tmp)
        else:
            with os.fdopen(fd, "wb") as f:
                f.write(data.encode() if isinstance(data, str) else bytes(data))
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError(path, f"cannot write: {_os_problem(exc)}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def check_writable(path: str | os.PathLike, what: str | None = None, directory: bool = False) -> Path:
    """Check before the work starts that ``path`` can be written; return it.

    Creates the missing parent folders (``directory``: the folder itself) and probes them with a
    temporary file, so a read-only folder, a parent that is a file, or a full disk is reported now,
    not after hours of training. ``what`` names the option in the message (e.g. ``--out``).

    Raises:
        InputError: naming the path (and ``what``) and the problem.
    """
    path = Path(path)
    folder = path if directory else path.parent
    if not directory and path.is_dir():
        raise InputError(path, "is a folder, expected a file path", what)
    if directory and path.exists() and not path.is_dir():
        raise InputError(path, "is a file, expected a folder", what)
    for parent in [folder, *folder.parents]:
        if parent.exists():
            if not parent.is_dir():
                raise InputError(path, f"cannot write: {parent} is a file, not a folder", what)
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise InputError(path, f"cannot write: {_os_problem(exc)}", what) from None
    return path


class LockedError(InputError):
    """Another live process holds the lock."""


def lock_path_of(path: str | os.PathLike, folder: bool = False) -> Path:
    """The lock file guarding ``path``: ``<folder>/.lock`` for a folder, ``<file>.lock`` for a file."""
    path = Path(path)
    return path / ".lock" if folder else path.with_name(path.name + ".lock")


def _holder_text(info: dict) -> str:
    since = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(info.get("started", 0)))
    cmd = info.get("command", "?")
    return f"pid {info.get('pid', '?')} on {info.get('host', '?')} ({cmd}, since {since})"


def _read_holder(f) -> dict:
    try:
        f.seek(0)
        return json.loads(f.read() or "{}")
    except (OSError, ValueError):
        return {}


@contextlib.contextmanager
def exclusive_lock(
    path: str | os.PathLike, what: str = "output", folder: bool = False, log: Callable[[str], None] | None = None
) -> Iterator[Path]:
    """Hold the exclusive lock of ``path`` (a file or a run folder) for the ``with`` block.

    The lock file (:func:`lock_path_of`) holds JSON ``{pid, host, command, started}`` of the holder. A
    lock file whose holder is gone (the kernel released its flock) is taken over; ``log`` (default:
    stderr) gets one line about it. The lock file is removed on exit.

    Args:
        path: what is guarded: an output file (its folder is created) or, with ``folder``, a run folder
            (created).
        what: a word for the message (``--run-dir``, ``--out``).
        log: where the stale-lock notice goes (default: stderr).
    Raises:
        LockedError: another live process holds it (the message names that process).
        InputError: the lock file cannot be created.
    Yields:
        the lock file's path.
    """
    path = Path(path)
    try:
        (path if folder else path.parent).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(path, f"cannot create the folder: {_os_problem(exc)}", what) from None
    lock = lock_path_of(path, folder)
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    while True:
        try:
            f = open(lock, "a+")
        except OSError as exc:
            raise InputError(lock, f"cannot create the lock file: {_os_problem(exc)}", what) from None
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _read_holder(f)
            f.close()
            raise LockedError(
                path, f"in use by another run: {_holder_text(holder)}; wait for it or use another output", what
            ) from None
        try:  # the previous holder may have removed the file between our open and our flock: retry
            same = os.fstat(f.fileno()).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        f.close()
    previous = _read_holder(f)
    if previous.get("pid"):
        log(f"{lock}: taking over a stale lock of {_holder_text(previous)}, which is no longer running")
    info = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "command": " ".join(map(str, sys.argv))[:300],
        "started": time.time(),
    }
    f.seek(0)
    f.truncate()
    f.write(json.dumps(info))
    f.flush()
    try:
        yield lock
    finally:
        with contextlib.suppress(OSError):
            lock.unlink()
        f.close()
