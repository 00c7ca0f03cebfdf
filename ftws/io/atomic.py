"""Atomic file writes: a result file or figure is either complete or untouched.

A write goes to a temporary file beside the target, named
``.NAME.<pid>.<random><suffix>``, and is moved over the target only when
complete.  Around it:

* a lock: ``.NAME.lock`` beside the target, held (``flock``, non-blocking)
  for the whole write and removed after, so a second ftws run writing the
  same file is refused instead of silently racing it (:func:`target_lock`);
* SIGTERM raises inside the write, so the temporary file is removed before
  the process ends as the signal asks;
* temporaries that a killed run (SIGKILL, power loss) left behind for the
  same target are removed by the next write: their owning pid is gone, or
  started after they were written (a reused pid);
* a symlink is written through (its target is replaced, the link kept), an
  existing file keeps its permissions, and a read-only file is refused.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import re
import secrets
import signal
import stat
import threading
from pathlib import Path


class ConcurrentWriteError(RuntimeError):
    """Another process holds the lock of the file this one is about to write."""


class _Terminated(BaseException):
    """SIGTERM arrived during a write (a BaseException: no ``except Exception`` swallows it)."""


# Locks this process holds: resolved target -> [fd, depth]; a nested write of the same target
# (the cache locks around compute and write, the write locks again) reuses the lock.
_HELD: dict[str, list] = {}
_HELD_GUARD = threading.Lock()


def resolve_target(path) -> Path:
    """The file a write to ``path`` should replace: a symlink's target, not the link."""
    path = Path(path).expanduser()
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def lock_path(path) -> Path:
    path = resolve_target(path)
    return path.parent / f".{path.name}.lock"


def _acquire(lock: Path, target: Path) -> int:
    """An fd holding the flock of ``lock``, the file now at that path (another run may have removed it)."""
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise ConcurrentWriteError(
                f"another ftws run is writing {target} (it holds {lock}); wait for it to finish or choose another file"
            ) from None
        except BaseException:
            os.close(fd)
            raise
        try:
            current = os.stat(lock)
        except FileNotFoundError:
            current = None
        if current is not None and os.path.samestat(current, os.fstat(fd)):
            return fd
        os.close(fd)  # the holder removed it as we opened it: take the new one


@contextlib.contextmanager
def target_lock(path):
    """Hold the lock of ``path`` (``.NAME.lock`` beside it) or raise :class:`ConcurrentWriteError`.

    Never waits: a run that finds another one writing the same file is told
    so at once.  Re-entrant within a process.  The lock file is removed
    while still held, and a run that locked a removed file retries on the
    new one, so no two runs ever both hold the lock and none is left behind.
    """
    target = resolve_target(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    key = str(target.absolute())
    with _HELD_GUARD:
        held = _HELD.get(key)
        if held is not None:
            held[1] += 1
    if held is None:
        fd = _acquire(lock_path(target), target)
        with _HELD_GUARD:
            _HELD[key] = held = [fd, 1]
    try:
        yield target
    finally:
        with _HELD_GUARD:
            held[1] -= 1
            release = held[1] == 0 and _HELD.pop(key, None) is held
        if release:
            _release(key, held)


def _release(key: str, held: list) -> None:
    try:
        os.unlink(Path(key).parent / f".{Path(key).name}.lock")
    except FileNotFoundError:
        pass
    finally:
        os.close(held[0])  # closing the descriptor releases the flock


def _release_all() -> None:
    """Give up every lock this process holds: it is about to end (SIGTERM)."""
    with _HELD_GUARD:
        held = list(_HELD.items())
        _HELD.clear()
    for key, entry in held:
        _release(key, entry)


def _process_start(pid: int) -> float | None:
    """When process ``pid`` started (seconds since the epoch), from /proc; None where unknown."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        with open("/proc/stat") as fh:
            boot = next(float(line.split()[1]) for line in fh if line.startswith("btime "))
        return boot + int(fields[19]) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, StopIteration):
        return None


def _is_stale(pid: int, written: float) -> bool:
    """A temporary of process ``pid`` written at ``written`` belongs to no running write."""
    if pid == os.getpid():
        return True  # this process holds the target's lock and is not writing it: a leftover
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        pass  # alive, another user's
    started = _process_start(pid)
    return started is not None and started > written + 1.0  # the pid was reused since


def remove_stale_temporaries(target: Path) -> list[Path]:
    """Remove the temporaries that killed writes of ``target`` left beside it; returns them."""
    pattern = re.compile(rf"^\.{re.escape(target.name)}\.(\d+)\.[0-9a-f]+(\.[^.]*)?$")
    removed: list[Path] = []
    try:
        entries = list(os.scandir(target.parent))
    except FileNotFoundError:
        return removed
    for entry in entries:
        match = pattern.match(entry.name)
        if not match:
            continue
        try:
            if _is_stale(int(match.group(1)), entry.stat(follow_symlinks=False).st_mtime):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
        except FileNotFoundError:
            pass
    return removed


@contextlib.contextmanager
def _sigterm_raises():
    """Within the block SIGTERM raises :class:`_Terminated`; the previous handler is restored after.

    Only in the main thread (the only one that may set handlers), and not
    where SIGTERM is ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.getsignal(signal.SIGTERM)
    if previous == signal.SIG_IGN:
        yield
        return

    def terminate(signum, frame):
        raise _Terminated

    signal.signal(signal.SIGTERM, terminate)
    try:
        yield
    except _Terminated:
        # The temporary file is gone by now; so go the locks (the cache's too, held around this
        # write), and the process ends the way the signal asks, by the previous handler.
        _release_all()
        signal.signal(signal.SIGTERM, previous)
        signal.raise_signal(signal.SIGTERM)
        raise  # the previous handler chose to go on: the write is still aborted
    finally:
        signal.signal(signal.SIGTERM, previous)


def _mode_for(target: Path) -> int:
    """The permissions the new file gets: the existing file's, else the usual ones (umask applied)."""
    try:
        st = os.stat(target)
    except FileNotFoundError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{target} exists and is not a regular file; refusing to replace it")
    mode = stat.S_IMODE(st.st_mode)
    if not mode & 0o222 or not os.access(target, os.W_OK):
        raise PermissionError(
            errno.EACCES, f"{target} is read-only (mode {mode:o}); refusing to replace it (chmod u+w to allow)"
        )
    return mode


@contextlib.contextmanager
def atomic_write(path: Path, suffix: str = ""):
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on any error it is removed.

    So an interrupted or failed write never leaves a half-written file, and
    never touches the old one (see the module doc for the lock, SIGTERM,
    leftovers, symlinks and permissions).
    """
    with target_lock(path) as target:
        remove_stale_temporaries(target)
        mode = _mode_for(target)
        tmp = target.parent / f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}{suffix}"
        with _sigterm_raises():
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
            try:
                yield str(tmp)
                os.chmod(tmp, mode)
                os.replace(tmp, target)
            except BaseException:
                try:
                    os.unlink(tmp)
                except FileNotFoundError:
                    pass
                raise
