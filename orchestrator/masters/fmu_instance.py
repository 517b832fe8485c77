"""One FMI 2.0 or 3.0 co-simulation FMU instance under fmpy, with its log captured.

:class:`FmuInstance` extracts an FMU, instantiates it with a logger that keeps every message,
sets parameters by name with the right FMI type, and turns a failing FMI call into an
:class:`FmuError` that names the instance, the call, the simulation time and the FMU's own
log message. Hot-path getters and setters take preallocated value-reference arrays.
"""

from __future__ import annotations

import atexit
import hashlib
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi2 import calloc as _calloc
from fmpy.fmi2 import free as _free
from fmpy.fmi3 import FMU3Slave

from orchestrator.exchange.fmi_types import kind, type_name
from orchestrator.exchange.interpreter import is_carried

STATUS_NAMES = ("OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING")

_EXTRACTED: dict[str, tuple[str, dict[str, int]]] = {}
"""One extraction per FMU content per process (keyed by the file's SHA-256, so the same FMU met
under two paths, say in the FMU folder and inside an SSP, is one), with the size of every file in
it. Every instance of the same FMU then loads the same shared library, and an extraction folder
that lost files since (a temporary-file cleaner, a test's teardown) is extracted anew instead of
giving an FMU without its slave module. The interpreter an FMU carries is not extracted: in this
process (a Python host) the FMU runs in this interpreter."""


def _intact(folder: str, manifest: dict[str, int]) -> bool:
    root = Path(folder)
    try:
        return all((root / name).stat().st_size == size for name, size in manifest.items())
    except OSError:
        return False


def _extracted(path: Path) -> str:
    import zipfile

    key = hashlib.sha256(path.read_bytes()).hexdigest()
    known = _EXTRACTED.get(key)
    if known is not None and _intact(*known):
        return known[0]
    from orchestrator.scratch import scratch_folder

    folder = str(scratch_folder(path.stem))
    with zipfile.ZipFile(path) as archive:
        members = [i for i in archive.infolist() if not i.is_dir() and not is_carried(i.filename)]
        for info in members:
            if info.filename.startswith("/") or ".." in Path(info.filename).parts:
                raise ValueError(f"{path}: the entry {info.filename!r} points outside the FMU's folder")
        archive.extractall(folder, members)
        manifest = {i.filename: i.file_size for i in members}
    _EXTRACTED[key] = (folder, manifest)
    return folder


_CALLBACKS: list = []
"""Every logger callback handed to an FMU, kept for the life of the process: an FMU's runtime may
still hold the pointer after the instance is gone (the runtime keeps a freed instance as a
tombstone, and an FMU of another runtime may log late)."""


@atexit.register
def remove_extracted() -> None:
    for folder, _ in _EXTRACTED.values():
        shutil.rmtree(folder, ignore_errors=True)


@dataclass(frozen=True)
class LogMessage:
    status: str
    category: str
    message: str


class FmuError(RuntimeError):
    """An FMI call of one instance failed."""

    def __init__(self, instance: str, call: str, time_s: float | None, status: str, log: list[LogMessage]):
        errors = [m.message for m in log if m.status in ("ERROR", "FATAL", "DISCARD")]
        detail = errors[-1] if errors else (log[-1].message if log else "no log message")
        when = f" at t = {time_s:.6g} s" if time_s is not None else ""
        super().__init__(f"FMU '{instance}': {call} failed{when} with status {status}: {detail}")
        self.instance = instance
        self.call = call
        self.time_s = time_s
        self.status = status
        self.log = list(log)


class FmuInstance:
    """An instantiated co-simulation FMU."""

    def __init__(self, fmu_path: str | Path, instance_name: str, logging_on: bool = True):
        self.path = Path(fmu_path)
        self.instance_name = instance_name
        self.model_description = read_model_description(str(self.path))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self._unzip_dir = _extracted(self.path)
        self.log: list[LogMessage] = []
        self.fmi3 = self.model_description.fmiVersion.startswith("3.")
        """An FMI 3.0 FMU (else 2.0): the calls are ``fmi3...`` with their own arguments."""
        self.prefix = "fmi3" if self.fmi3 else "fmi2"
        cs = self.model_description.coSimulation
        self.slave = (FMU3Slave if self.fmi3 else FMU2Slave)(
            guid=self.model_description.guid,
            unzipDirectory=self._unzip_dir,
            modelIdentifier=cs.modelIdentifier,
            instanceName=instance_name,
        )
        self._freed = False
        self.failed = False
        self.initialized = False
        try:
            if self.fmi3:
                self.slave.instantiate(loggingOn=logging_on, logMessage=self._log_message_3())
                _CALLBACKS.append(self.slave.logMessage)  # fmpy's C callback of the logger
            else:
                self.slave.instantiate(callbacks=self._make_callbacks(), loggingOn=logging_on)
        except Exception as exc:
            self._freed = True
            call = "fmi3InstantiateCoSimulation" if self.fmi3 else "fmi2Instantiate"
            raise FmuError(instance_name, call, None, "ERROR", self.log) from exc
        self.failed = False
        """Set once an FMI call has failed: the instance then takes no further calls."""

    # -- logging ------------------------------------------------------------------------------
    def _keep(self, status: int, category: bytes | None, text: str) -> None:
        self.log.append(
            LogMessage(
                STATUS_NAMES[status] if 0 <= status < 6 else str(status),
                (category or b"").decode("utf-8", "replace"),
                text,
            )
        )

    def _log_message_3(self):
        def log_message(_env, status, category, message):  # FMI 3.0: the message is plain text
            self._keep(status, category, (message or b"").decode("utf-8", "replace"))

        return log_message

    def _make_callbacks(self) -> fmi2CallbackFunctions:
        def logger(_env, _name, status, category, message):
            # the message is a printf format: '%%' stands for '%'
            self._keep(status, category, (message or b"").decode("utf-8", "replace").replace("%%", "%"))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(_free)
        _CALLBACKS.append((callbacks, callbacks.logger))
        return callbacks

    def _call(self, call: str, func, *args, time_s: float | None = None):
        try:
            return func(*args)
        except Exception as exc:
            self.failed = True
            status = getattr(exc, "status", None)
            name = STATUS_NAMES[status] if isinstance(status, int) and 0 <= status < 6 else "ERROR"
            raise FmuError(self.instance_name, call, time_s, name, self.log) from exc

    # -- variables ----------------------------------------------------------------------------
    def vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise KeyError(f"FMU '{self.instance_name}' ({self.path.name}) has no variable '{name}'") from None

    def set_values(self, values: dict[str, Any]) -> None:
        """Set variables by name, each with its declared FMI type."""
        for name, value in values.items():
            var = self.variables.get(name)
            if var is None:
                raise KeyError(f"FMU '{self.instance_name}' ({self.path.name}) has no variable '{name}'")
            setter = self._accessor("set", kind(var))
            if kind(var) == "String":  # a number given on the command line keeps the text it was given
                value = getattr(value, "text", None) or str(value)
            elif kind(var) == "Integer":
                value = int(value)
            self._call(f"set {name}", setter, [var.valueReference], [value])

    def _accessor(self, direction: str, value_kind: str):
        """fmpy's getter or setter of one type (``direction`` "get" or "set")."""
        return getattr(self.slave, f"{direction}{type_name(value_kind, self.fmi3)}")

    def get_real(self, names: list[str]) -> list[float]:
        return self._accessor("get", "Real")([self.vr(n) for n in names])

    def get(self, name: str) -> Any:
        var = self.variables[name]
        return self._accessor("get", kind(var))([var.valueReference])[0]

    # -- life cycle ---------------------------------------------------------------------------
    def enter_initialization(
        self, parameters: dict[str, Any] | None = None, start_time: float = 0.0, stop_time: float | None = None
    ) -> None:
        """Set up the experiment, enter initialisation mode and set the parameters."""
        if self.fmi3:
            enter = self.slave.enterInitializationMode
            self._call("fmi3EnterInitializationMode", enter, None, start_time, stop_time, time_s=start_time)
        else:
            self._call(
                "fmi2SetupExperiment", self.slave.setupExperiment, None, start_time, stop_time, time_s=start_time
            )
            self._call("fmi2EnterInitializationMode", self.slave.enterInitializationMode, time_s=start_time)
        self.set_values(parameters or {})

    def exit_initialization(self, start_time: float = 0.0) -> None:
        self._call(f"{self.prefix}ExitInitializationMode", self.slave.exitInitializationMode, time_s=start_time)
        self.initialized = True

    def initialize(
        self,
        parameters: dict[str, Any] | None = None,
        inputs: dict[str, Any] | None = None,
        start_time: float = 0.0,
        stop_time: float | None = None,
    ) -> None:
        self.enter_initialization(parameters, start_time, stop_time)
        self.set_values(inputs or {})
        self.exit_initialization(start_time)

    def do_step(self, time_s: float, step_s: float) -> None:
        self._call(f"{self.prefix}DoStep", self.slave.doStep, time_s, step_s, time_s=time_s)

    def free(self) -> None:
        """Terminate (if initialised and not failed) and free the instance.

        The FMUs' runtime (``fmus/native/fmi2_runtime.c``) keeps a failed instance intact, so it is
        freed like any other. The shared library stays loaded: it runs inside this process's Python
        interpreter, and unloading it while that lives gains nothing."""
        if self._freed:
            return
        self._freed = True
        terminate, free = (
            (self.slave.fmi3Terminate, self.slave.fmi3FreeInstance)
            if self.fmi3
            else (self.slave.fmi2Terminate, self.slave.fmi2FreeInstance)
        )
        if self.initialized and not self.failed:
            terminate(self.slave.component)
        free(self.slave.component)

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc) -> None:
        self.free()
