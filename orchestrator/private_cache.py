"""The user's own cache folder for what this tool compiles (the master's C loop, the FMUs' compiled
physics): ``$XDG_CACHE_HOME/fchev-cosim`` or ``~/.cache/fchev-cosim``, mode 0700 and owned by this
user, so that a library another user could have planted there is never loaded."""

from __future__ import annotations

import os
from pathlib import Path


def private_cache() -> Path | None:
    """The folder, made if needed; None when it cannot be made private to this user."""
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "fchev-cosim"
    try:
        base.mkdir(parents=True, exist_ok=True, mode=0o700)
        info = base.stat()
        if info.st_uid != os.getuid():
            return None
        if info.st_mode & 0o077:
            os.chmod(base, 0o700)
    except OSError:
        return None
    return base
