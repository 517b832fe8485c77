"""Output folders this tool owns: written whole, marked, locked, never another's files replaced.

Every folder a command of this tool writes carries a marker file, :data:`MARKER`, naming the
command that wrote it. Two kinds of writer:

- :class:`OutputFolder` (``run``, ``batch``'s runs): the command writes into a fresh folder beside
  ``--out`` (``.<name>.partial-<pid>``) and moves it into place when it ends, failed or interrupted
  runs included, so ``--out`` never holds a mix of two runs. A write that fails for want of space
  (``ENOSPC``, ``EDQUOT``, ``EFBIG``) discards the partial folder instead: no truncated file is moved
  into place, and what ``--out`` held stays.
- :class:`WorkFolder` (tuning, the studies): the command writes in place (checkpoints as it goes),
  into an empty folder, or with ``--resume`` into one the same command marked.

Both refuse a non-empty folder unless it is the same tool's (``--replace`` for a run, ``--resume``
for a study). A run's marker holds the manifest of the files it wrote: ``--replace`` refuses a
folder that holds any other (a note the user added), naming it, and a folder another command
wrote. Neither writes into or replaces the current folder, one of its parents, a home folder or a
repository (:func:`protected_reason`). ``--out`` given as a symbolic link is followed:
the folder it points to is the one written, the link stays. A second command on the same folder at
the same time is refused (an exclusive ``flock`` on ``.<name>.lock`` beside it, released by the
kernel if the process dies); a later command removes the partial folder and lock a killed one left.
That ``--out`` can be written is found out here, before any simulating.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import re
import shutil
from pathlib import Path

MARKER = ".fchev-output"
"""The file that marks a folder as written by this tool (JSON: the command that wrote it)."""
WRITE_FAILURES = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def protected_reason(folder: Path) -> str | None:
    """Why ``folder`` must never be written into or replaced by an output, or None."""
    p = folder.resolve()
    cwd, home = Path.cwd().resolve(), Path.home().resolve()
    if p == cwd or p in cwd.parents:
        return "it is the current folder or one of its parents"
    if p == home or p in home.parents:
        return "it is a home folder or one of its parents"
    if (p / ".git").exists():
        return "it is a repository (it holds .git)"
    for source, what in _sources():
        if p == source or source in p.parents:
            return f"it is inside {what} ({source}), which the FMU build would pack into every FMU"
    return None


def _sources() -> list[tuple[Path, str]]:
    """The folders the FMUs and this tool are made from: an output inside one of them would be
    packed into the next build's FMUs, or shadow the tool's own modules."""
    from orchestrator.exchange.build import COMPONENTS_SOURCE, CYCLES_SOURCE, FMU_SOURCES

    package = Path(__file__).resolve().parents[1]
    return [
        (COMPONENTS_SOURCE.resolve(), "the physics package"),
        (FMU_SOURCES.resolve(), "the FMU sources"),
        (CYCLES_SOURCE.resolve(), "the shipped drive cycles"),
        (package, "the orchestrator package"),
    ]


def marker_of(folder: Path) -> dict | None:
    """The marker's content when ``folder`` was written by this tool, else None."""
    try:
        data = json.loads((folder / MARKER).read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_marker(folder: Path, command: str, files: list[str] | None = None) -> None:
    """Mark ``folder`` as this tool's, written by ``command``; ``files``: the manifest of what it
    wrote (paths relative to the folder), which a later ``--replace`` may remove and nothing else."""
    content: dict = {"tool": "fchev-cosim", "command": command}
    if files is not None:
        content["files"] = files
    (folder / MARKER).write_text(json.dumps(content) + "\n")


def files_in(folder: Path) -> list[str]:
    """Every file under ``folder`` but the marker, relative to it, sorted."""
    return sorted(
        str(p.relative_to(folder)) for p in folder.rglob("*") if (p.is_file() or p.is_symlink()) and p.name != MARKER
    )


def not_written_here(folder: Path) -> list[str]:
    """The files in a folder this tool marked that its manifest does not list (a note the user
    added); a marker without a manifest lists nothing, so every file is counted."""
    marker = marker_of(folder) or {}
    return sorted(set(files_in(folder)) - set(marker.get("files", [])))


def _resolved(out: str | Path) -> Path:
    out = Path(out).absolute()
    return out.resolve() if out.is_symlink() else out


def _refuse_unusable(out: Path) -> None:
    """A file, or a folder no output may be written into or replace (:func:`protected_reason`)."""
    if out.exists() and not out.is_dir():
        raise OutputFolderError(f"--out {out} is a file, not a folder")
    reason = protected_reason(out)
    if reason:
        raise OutputFolderError(f"--out {out}: refused, {reason}; give a folder of its own for the outputs")


def _is_nonempty_dir(folder: Path) -> bool:
    return folder.is_dir() and any(folder.iterdir())


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_leftovers(out: Path) -> list[Path]:
    """Remove the partial and replaced folders that a killed command left beside ``out`` (only
    this tool's: named after ``out``, marked, and of a process that no longer runs)."""
    removed = []
    pattern = re.compile(rf"^\.{re.escape(out.name)}\.(partial|old)-(\d+)$")
    try:
        siblings = list(out.parent.iterdir())
    except OSError:
        return removed
    for sibling in siblings:
        m = pattern.match(sibling.name)
        if (
            m
            and sibling.is_dir()
            and not sibling.is_symlink()
            and not _process_alive(int(m.group(2)))
            and marker_of(sibling) is not None
        ):
            shutil.rmtree(sibling, ignore_errors=True)
            removed.append(sibling)
    return removed


class _Lock:
    """An exclusive flock on ``.<name>.lock`` beside ``out``."""

    def __init__(self, out: Path):
        self.path = out.parent / f".{out.name}.lock"
        try:
            self._file = open(self.path, "a")  # noqa: SIM115 (held for the folder's lifetime)
        except OSError as exc:
            raise OutputFolderError(f"--out {out}: cannot create {self.path} ({exc.strerror})") from None
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.close()
            raise OutputFolderError(f"--out {out} is being written by another command right now") from None

    def release(self) -> None:
        if not self._file.closed:
            try:
                self.path.unlink()
            except OSError:
                pass
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()


class OutputFolderError(RuntimeError):
    """The output folder cannot be used; the message names it and says why."""


class OutputFolder:
    """Use as ``with OutputFolder(out, replace) as folder: ... write into folder.path ...``; the
    folder is moved to ``out`` when the block ends, however it ends."""

    def __init__(self, out: str | Path, replace: bool = False, command: str = "run"):
        self.out = _resolved(out)
        self.replace = replace
        self.command = command
        parent = self.out.parent
        _refuse_unusable(self.out)
        if _is_nonempty_dir(self.out):
            if not replace:
                raise OutputFolderError(
                    f"--out {self.out} is not empty (it holds an earlier run?); give --replace to "
                    "replace it, or another folder"
                )
            marker = marker_of(self.out)
            if marker is None:
                raise OutputFolderError(
                    f"--out {self.out} holds files this tool did not write (no {MARKER}): "
                    "--replace replaces only an earlier output of this tool; give another folder"
                )
            if marker.get("command") != command:
                raise OutputFolderError(
                    f"--out {self.out} holds the output of '{marker.get('command')}', not of '{command}': "
                    "--replace replaces only an earlier output of the same command; give another folder"
                )
            foreign = not_written_here(self.out)
            if foreign:
                more = f" and {len(foreign) - 1} more" if len(foreign) > 1 else ""
                raise OutputFolderError(
                    f"--out {self.out} holds {foreign[0]}{more}, which this tool did not write: move it "
                    "elsewhere, or give another folder (--replace removes only the files of the earlier run)"
                )
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputFolderError(f"--out {self.out}: cannot create {parent} ({exc.strerror})") from None
        if not os.access(parent, os.W_OK | os.X_OK) or (self.out.is_dir() and not os.access(self.out, os.W_OK)):
            raise OutputFolderError(f"--out {self.out}: {parent} is not writable")
        self._lock = _Lock(self.out)
        clean_leftovers(self.out)
        self.path = parent / f".{self.out.name}.partial-{os.getpid()}"
        if self.path.is_dir() and marker_of(self.path) is not None:
            shutil.rmtree(self.path, ignore_errors=True)
        try:
            self.path.mkdir()
            write_marker(self.path, command)
        except OSError as exc:
            self._lock.release()
            raise OutputFolderError(f"--out {self.out}: cannot create {self.path} ({exc.strerror})") from None

    def commit(self) -> Path:
        """Move the written folder to ``out`` (replacing what was there) and release the lock."""
        try:
            write_marker(self.path, self.command, files_in(self.path))  # the manifest of what was written
            if self.out.exists():
                old = self.out.with_name(f".{self.out.name}.old-{os.getpid()}")
                os.replace(self.out, old)
                os.replace(self.path, self.out)
                shutil.rmtree(old, ignore_errors=True)
            else:
                os.replace(self.path, self.out)
        finally:
            self._release()
        return self.out

    _discarded = False

    def discard(self) -> None:
        """Remove the partial folder and release the lock; ``out`` keeps what it held."""
        self._discarded = True
        try:
            shutil.rmtree(self.path, ignore_errors=True)
        finally:
            self._release()

    def _release(self) -> None:
        self._lock.release()

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if isinstance(exc, OSError) and exc.errno in WRITE_FAILURES:
            self.discard()
            raise OutputFolderError(
                f"--out {self.out}: writing the outputs failed ({exc.strerror}); nothing was "
                "moved into place and the folder keeps what it held"
            ) from exc
        if not self._discarded:
            self.commit()


class WorkFolder:
    """A folder a long command writes in place (tuning, the studies: checkpoints as they go). Use as
    ``with WorkFolder(out, "tune", resume) as folder: ...``: an empty or new folder, or with
    ``resume`` one the same command marked; locked while the command runs."""

    def __init__(self, out: str | Path, command: str, resume: bool = False):
        self.out = _resolved(out)
        _refuse_unusable(self.out)
        if _is_nonempty_dir(self.out):
            marker = marker_of(self.out)
            if marker is None:
                raise OutputFolderError(
                    f"--out {self.out} holds files this tool did not write (no {MARKER}); give an empty or new folder"
                )
            if marker.get("command") != command:
                raise OutputFolderError(
                    f"--out {self.out} holds the output of '{marker.get('command')}', not of "
                    f"'{command}'; give another folder"
                )
            if not resume:
                raise OutputFolderError(
                    f"--out {self.out} holds an earlier '{command}'; give --resume to continue it, or another folder"
                )
        try:
            self.out.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputFolderError(f"--out {self.out}: cannot create {self.out.parent} ({exc.strerror})") from None
        self._lock = _Lock(self.out)
        self._created = not self.out.exists()
        self._marked = marker_of(self.out) is None
        try:
            self.out.mkdir(exist_ok=True)
            write_marker(self.out, command)
        except OSError as exc:
            self._lock.release()
            raise OutputFolderError(f"--out {self.out}: cannot write into it ({exc.strerror})") from None
        self.path = self.out

    def close(self, failed: bool = False) -> None:
        """Release the lock; after a failure that wrote nothing, take back the marker (and the
        folder, when this command made it), so a refused command leaves nothing behind."""
        try:
            if failed and self._marked and [p.name for p in self.out.iterdir()] == [MARKER]:
                (self.out / MARKER).unlink()
                if self._created:
                    self.out.rmdir()
        except OSError:
            pass
        self._lock.release()

    def __enter__(self) -> WorkFolder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(failed=exc_type is not None)
