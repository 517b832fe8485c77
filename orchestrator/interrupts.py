"""SIGINT, SIGTERM and SIGHUP as a request to stop, checked by the master at every step.

Inside ``with StopRequest() as stop:`` the two signals set ``stop.signal`` instead of raising in
whatever code runs (an FMU call included): the master sees it at the next step and ends the run as
an interruption, its partial results are written like a failed run's, and the command exits with
128 + the signal's number (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP). A second Ctrl-C while the results
are being written is ignored as well; the handlers in force before are restored at the end.
"""

from __future__ import annotations

import signal

SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))
"""Ctrl-C, a kill, and a closed terminal (SIGHUP) all stop a run the same way, its results kept."""


class StopRequest:
    def __init__(self):
        self.signal: int | None = None
        self._previous: dict[int, object] = {}

    def _handle(self, signum, _frame) -> None:
        if self.signal is None:
            self.signal = signum

    def __call__(self) -> bool:
        """Whether a stop was asked for."""
        return self.signal is not None

    @property
    def name(self) -> str:
        return signal.Signals(self.signal).name if self.signal is not None else ""

    @property
    def exit_code(self) -> int:
        return 128 + self.signal if self.signal is not None else 0

    def __enter__(self) -> StopRequest:
        for s in SIGNALS:
            try:
                self._previous[s] = signal.signal(s, self._handle)
            except ValueError:  # not the main thread: signals stay as they are
                pass
        return self

    def __exit__(self, *exc) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)
