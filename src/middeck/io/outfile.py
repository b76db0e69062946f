"""Single output files written whole, under a lock, replacing only middeck's own output.

The folder writers' rules (:mod:`middeck.io.outdir`) for a command whose output is one file
(``bench --out``, ``fit-air-system --toml``, ``airflow import --out``)::

    from middeck.io.outfile import OutputFile

    with OutputFile(args.out, "benchmark results", is_ours=is_bench_json, force=True) as out:
        write_json(out.path, results)  # out.path: a temporary beside the target
    # here args.out is complete; before, it was the old file or nothing

1. **Checks, before anything is created**: a non-empty name without NUL that fits the file
   system; not a folder; if something is there, a regular file (a FIFO, a device, a socket is
   refused without being opened) that ``is_ours`` recognises as middeck's own output; and, for an
   existing file, ``force`` (or ``replace_own=True`` for a writer that updates its own file, as
   the benchmarks do). The nearest existing ancestor must be a writable folder.
2. **An exclusive lock** (``fcntl.flock`` on ``.<name>-<hash>.middeck-lock`` beside the target),
   held until the file is in place; a second writer of the same target is refused at once. The
   kernel releases a killed writer's lock.
3. **A temporary beside the target** (``.<name>-<hash>.middeck-tmp-XXXXXX``) receives the file;
   on success it is fsynced and renamed over the target in one step (and the target is checked
   again under the lock, so a file that appeared meanwhile is not replaced unless it is ours).
4. **On an exception** the temporary is removed and the target is untouched. Temporaries that a
   killed writer of the same target left are removed by the next writer.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

from . import faults
from .outdir import OutputError


class OutputFileError(OutputError):
    """An output file that cannot be written: one line, naming the option."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class OutputFile:
    """One output file written whole under an exclusive lock (see the module docstring).

    Parameters
    ----------
    path : the file to write.
    what : what it holds, for messages ("the benchmark results", "an air field").
    is_ours : called with the path of an existing regular file: True when middeck wrote it.
    force : replace an existing file of middeck's.
    replace_own : replace an existing file of middeck's without ``force`` (a results file that
        each run updates).
    option : the option that named the file, for messages (``--out``).
    suffixes : if given, the name must end in one of them.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        what: str,
        is_ours: Callable[[Path], bool],
        *,
        force: bool = False,
        replace_own: bool = False,
        option: str = "--out",
        suffixes: tuple[str, ...] = (),
    ):
        self.what = what
        self.is_ours = is_ours
        self.force = force
        self.replace_own = replace_own
        self.option = option
        self.raw = os.fspath(path)
        self.suffixes = suffixes
        self.target = self._checked_target()
        self.exists = self._check_existing()
        self._check_parent()
        self._lock_fd: int | None = None
        self._tmp: Path | None = None
        self._made: list[Path] = []
        self.path = self.target

    # ----------------------------------------------------------------- checks
    def _fail(self, message: str):
        raise OutputFileError(f"{self.option}: {message}")

    def _sibling(self, tag: str) -> str:
        name = self.target.name
        digest = hashlib.sha256(os.fsencode(name)).hexdigest()[:8]
        return f".{name[:100]}-{digest}.middeck-{tag}"

    def _checked_target(self) -> Path:
        raw = self.raw
        if not raw.strip():
            self._fail("must name a file (got an empty name)")
        if "\0" in raw:
            self._fail("the name holds a NUL character")
        p = Path(raw).expanduser()
        if p.name in ("", ".", "..") or raw.endswith(os.sep):
            self._fail(f"{raw!r} is not a file name; name the file to write")
        if self.suffixes and not p.name.lower().endswith(self.suffixes):
            self._fail(f"must name a {' or '.join(self.suffixes)} file (got {p.name!r})")
        try:
            name_max = os.pathconf(p.parent if p.parent.is_dir() else "/", "PC_NAME_MAX")
        except (OSError, ValueError):
            name_max = 255
        if len(os.fsencode(p.name)) > name_max:
            self._fail(f"the name is {len(os.fsencode(p.name))} bytes long; at most {name_max}")
        parent = Path(os.path.realpath(p.parent))
        target = parent / p.name
        if target.is_symlink():
            self._fail(f"{raw} is a symbolic link; middeck writes only regular files it owns")
        return target

    def _check_existing(self) -> bool:
        t = self.target
        try:
            st = os.lstat(t)
        except FileNotFoundError:
            return False
        except OSError as exc:
            self._fail(f"cannot inspect {self.raw} ({exc.strerror})")
        if stat.S_ISDIR(st.st_mode):
            self._fail(f"{self.raw} is a folder; give a file name")
        if not stat.S_ISREG(st.st_mode):
            self._fail(
                f"{self.raw} exists and is not a regular file (a FIFO, a device or a socket); "
                "middeck writes only regular files"
            )
        try:
            ours = bool(self.is_ours(t))
        except Exception:  # noqa: BLE001 - anything unreadable is not ours
            ours = False
        if not ours:
            self._fail(
                f"{self.raw} exists and was not written by middeck; it replaces only its own "
                f"output ({self.what}): choose another name"
            )
        if not (self.force or self.replace_own):
            self._fail(f"{self.raw} exists; use --force to replace it")
        return True

    def _check_parent(self) -> None:
        anc = self.target.parent
        while not anc.exists() and anc != anc.parent:
            anc = anc.parent
        if not anc.is_dir():
            self._fail(f"cannot create {self.target} ({anc} is not a folder)")
        if not os.access(anc, os.W_OK | os.X_OK):
            self._fail(f"cannot write to {self.target} (permission denied in {anc})")

    # ----------------------------------------------------------------- lock
    def _lock(self) -> None:
        lock = self.target.parent / self._sibling("lock")
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            self._fail(f"cannot write to {self.target.parent} ({exc.strerror})")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                self._fail(
                    f"another middeck command is writing {self.raw} now; wait for it to finish "
                    "or choose another name"
                )
            self._fail(f"cannot lock {self.raw} ({exc.strerror})")
        self._lock_fd = fd
        self._lock_path = lock

    def _unlock(self) -> None:
        if self._lock_fd is None:
            return
        with contextlib.suppress(OSError):
            os.unlink(self._lock_path)
        os.close(self._lock_fd)
        self._lock_fd = None

    def _repair(self) -> None:
        """Remove the temporaries that a killed writer of this target left."""
        prefix = self._sibling("tmp") + "-"
        with contextlib.suppress(OSError):
            for p in self.target.parent.iterdir():
                if p.name.startswith(prefix) and (p.is_file() or p.is_dir()):
                    if p.is_dir():
                        import shutil

                        shutil.rmtree(p, ignore_errors=True)
                    else:
                        p.unlink(missing_ok=True)

    # ----------------------------------------------------------------- protocol
    def __enter__(self) -> OutputFile:
        try:
            anc = self.target.parent
            missing = []
            while not anc.exists():
                missing.append(anc)
                anc = anc.parent
            for d in reversed(missing):
                try:
                    d.mkdir()
                except FileExistsError:
                    continue
                except OSError as exc:
                    self._fail(f"cannot create {d} ({exc.strerror})")
                self._made.append(d)
            self._lock()
            faults.point("locked")
            self._repair()
            self.exists = self._check_existing()  # again, now that no other writer can act
            fd, tmp = tempfile.mkstemp(prefix=self._sibling("tmp") + "-", dir=self.target.parent)
            os.close(fd)
            self._tmp = Path(tmp)
            self.path = self._tmp
        except BaseException:
            self._abort()
            raise
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self._abort()
            return
        try:
            self._commit()
        except BaseException:
            self._abort()
            raise
        self._unlock()

    def _commit(self) -> None:
        tmp = self._tmp
        assert tmp is not None
        if tmp.is_file():
            with open(tmp, "rb+") as f:
                os.fsync(f.fileno())
            os.chmod(tmp, 0o666 & ~_umask())
        self._check_existing()  # nothing foreign appeared while we wrote
        faults.point("write")
        os.replace(tmp, self.target)
        self._tmp = None
        self.path = self.target
        with contextlib.suppress(OSError):
            dfd = os.open(self.target.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)

    def _abort(self) -> None:
        if self._tmp is not None:
            if self._tmp.is_dir():
                import shutil

                shutil.rmtree(self._tmp, ignore_errors=True)
            else:
                self._tmp.unlink(missing_ok=True)
            self._tmp = None
        self._unlock()
        for d in reversed(self._made):
            with contextlib.suppress(OSError):
                d.rmdir()
        self._made = []
