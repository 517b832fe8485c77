"""A run's output folder, whole and its own.

A command writes into a fresh folder beside ``--out`` (``.<name>.partial-<pid>``) and moves it into
place when it ends, failed or interrupted runs included, so ``--out`` never holds a mix of two
runs: an existing non-empty folder is refused unless the user asks to replace it (it is then
replaced whole, at the end), and a second command writing the same folder at the same time is
refused (an exclusive ``flock`` on ``.<name>.lock`` beside it, released by the kernel if the
process dies). That ``--out`` can be written is found out here, before any simulating.
"""

from __future__ import annotations

import fcntl
import os
import shutil
from pathlib import Path


class OutputFolderError(RuntimeError):
    """The output folder cannot be used; the message names it and says why."""


class OutputFolder:
    """Use as ``with OutputFolder(out, replace) as folder: ... write into folder.path ...``; the
    folder is moved to ``out`` when the block ends, however it ends."""

    def __init__(self, out: str | Path, replace: bool = False):
        self.out = Path(out).absolute()
        self.replace = replace
        parent = self.out.parent
        if self.out.exists() and not self.out.is_dir():
            raise OutputFolderError(f"--out {self.out} is a file, not a folder")
        if self.out.is_dir() and any(self.out.iterdir()) and not replace:
            raise OutputFolderError(f"--out {self.out} is not empty (it holds an earlier run?); give --replace to "
                                    "replace it, or another folder")
        try:
            parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputFolderError(f"--out {self.out}: cannot create {parent} ({exc.strerror})") from None
        if not os.access(parent, os.W_OK | os.X_OK) or (self.out.is_dir() and not os.access(self.out, os.W_OK)):
            raise OutputFolderError(f"--out {self.out}: {parent} is not writable")
        self._lock_path = parent / f".{self.out.name}.lock"
        try:
            self._lock = open(self._lock_path, "w")  # noqa: SIM115 (held for the folder's lifetime)
        except OSError as exc:
            raise OutputFolderError(f"--out {self.out}: cannot create {self._lock_path} ({exc.strerror})") from None
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            raise OutputFolderError(f"--out {self.out} is being written by another run right now") from None
        self.path = parent / f".{self.out.name}.partial-{os.getpid()}"
        shutil.rmtree(self.path, ignore_errors=True)
        self.path.mkdir()

    def commit(self) -> Path:
        """Move the written folder to ``out`` (replacing what was there) and release the lock."""
        try:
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

    def _release(self) -> None:
        if not self._lock.closed:
            fcntl.flock(self._lock, fcntl.LOCK_UN)
            self._lock.close()
            try:
                self._lock_path.unlink()
            except OSError:
                pass

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(self, *exc) -> None:
        self.commit()
