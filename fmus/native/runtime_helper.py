"""The Python half of the FMUs' native runtime (``fmus/native/``, FMI 2.0 and 3.0), embedded in it
at build.

The C library calls these functions with the GIL held. They load the pythonfmu slave named by
``resources/slavemodule.txt``, keep ``sys.path`` bounded (one entry per FMU folder, entries of
vanished folders dropped), turn an exception into a message that says what to do and an FMI status,
and save and restore the slave's state together with the FMU's time, and read from the model description
which Real variables the runtime may hold in C between calls (:func:`real_io`).
"""

import importlib.util
import json
import os
import sys
import traceback

FMI2_ERROR, FMI2_FATAL = 3, 4
_ADDED_PATHS: set = set()
_MODULES: dict = {}
"""Slave modules by file path: each FMU folder's module is executed once per process."""


def _use_folder(resources: str) -> None:
    """Put this FMU's resources first on ``sys.path``. Folders that have vanished (a host that
    extracted an FMU and deleted it after use, as fmpy's ``simulate_fmu`` does) leave ``sys.path``,
    and the modules imported from them leave ``sys.modules``, so that the next FMU's imports find
    its own copies (objects already made from the old ones keep working)."""
    for entry in [p for p in _ADDED_PATHS if not os.path.isdir(p)]:
        _ADDED_PATHS.discard(entry)
        while entry in sys.path:
            sys.path.remove(entry)
        inside = os.path.join(entry, "")
        gone = [n for n, m in list(sys.modules.items()) if (getattr(m, "__file__", None) or "").startswith(inside)]
        for name in gone:
            del sys.modules[name]
    if resources not in sys.path:
        sys.path.insert(0, resources)
        _ADDED_PATHS.add(resources)


def _slave_class(module):
    from pythonfmu import Fmi2Slave

    named = getattr(module, module.__name__.rpartition("_")[2], None)
    if isinstance(named, type) and issubclass(named, Fmi2Slave):
        return named
    for value in vars(module).values():
        if isinstance(value, type) and issubclass(value, Fmi2Slave) and value.__module__ == module.__name__:
            return value
    raise RuntimeError(f"{module.__file__} defines no Fmi2Slave subclass")


def create_slave(resources: str, instance_name: str, visible: bool):
    """A new slave of the FMU whose resources folder is ``resources``."""
    if not os.path.isdir(resources):
        raise RuntimeError(
            f"the FMU's resources folder {resources} does not exist (was the FMU's extraction folder deleted?)"
        )
    marker = os.path.join(resources, "slavemodule.txt")
    try:
        with open(marker, encoding="utf-8") as f:
            name = f.read().strip()
    except OSError as exc:
        raise RuntimeError(f"cannot read {marker} ({exc.strerror}): the FMU's resources folder is incomplete") from None
    path = os.path.join(resources, f"{name}.py")
    if not os.path.isfile(path):
        raise RuntimeError(
            f"the slave module {path} named by slavemodule.txt is missing: the FMU's resources folder is incomplete"
        )
    _use_folder(resources)
    module = _MODULES.get(path)
    if module is None:
        unique = f"_fchev_fmu_{abs(hash(path)):x}_{name}"
        spec = importlib.util.spec_from_file_location(unique, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[unique] = module
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[unique]
            raise
        _MODULES[path] = module
    return _slave_class(module)(instance_name=instance_name, resources=resources, visible=bool(visible))


def describe(exc: BaseException, tb) -> tuple:
    """(FMI status, message) for an exception raised by a slave or by loading it."""
    version = ".".join(map(str, sys.version_info[:3]))
    if isinstance(exc, ModuleNotFoundError) and exc.name and exc.name.split(".")[0] in ("numpy", "scipy"):
        return FMI2_ERROR, (
            f"{exc.name.split('.')[0]} is not importable by {sys.executable} (Python {version}): "
            "pip install numpy scipy for that interpreter, or set FCHEV_FMU_PYTHON to a Python or "
            "venv that has them"
        )
    text = f"{type(exc).__name__}: {exc}"
    frames = traceback.extract_tb(tb) if tb is not None else []
    if frames:
        last = frames[-1]
        text += f" (in {os.path.basename(last.filename)}, line {last.lineno}, {last.name})"
    fatal = isinstance(exc, MemoryError | SystemError)
    return (FMI2_FATAL if fatal else FMI2_ERROR), text


def drain_log(queue: list) -> list:
    """The slave's queued messages as (status, category, text), and the queue emptied."""
    items = [(int(m.status), str(m.category), str(m.msg)) for m in queue]
    queue.clear()
    return items


def _initialised(slave) -> bool:
    return bool(getattr(slave, "_fmi_initialized", True))


def get_state(slave, time_s: float):
    """(the FMU's time, every variable's value, whether the FMU had left initialisation)."""
    return time_s, json.loads(json.dumps(slave._get_fmu_state())), _initialised(slave)


def set_state(slave, state) -> tuple:
    """Restore a state; (the FMU's time, whether it is now initialised). A state taken after
    initialisation and set before it (a warm start: FMI allows state calls from instantiation on)
    first makes the model from the state's parameters as ``exit_initialization_mode`` makes it;
    the state's values then replace the initial ones, and the FMU is in step mode at its time."""
    time_s, variables, initialised = state
    if initialised and not _initialised(slave):
        slave._set_fmu_state(json.loads(json.dumps(variables)))
        slave.enter_initialization_mode()
        slave.exit_initialization_mode()
    slave._set_fmu_state(json.loads(json.dumps(variables)))
    return float(time_s), _initialised(slave)


def state_to_bytes(slave, state) -> bytes:
    time_s, variables, initialised = state
    return json.dumps({"time_s": time_s, "variables": variables, "initialised": initialised}).encode("utf-8")


def state_from_bytes(slave, data: bytes):
    """A serialised state, checked for meaning as well as syntax: a finite, non-negative time, a
    value for every variable of the FMU and for nothing else, and a finite number for every Real
    (a state the model could not have reached is refused before it is applied)."""
    import math

    try:
        raw = json.loads(data.decode("utf-8"))
        time_s, variables, initialised = float(raw["time_s"]), raw["variables"], raw.get("initialised", True)
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(f"the serialised FMU state is damaged ({exc})") from None
    if not math.isfinite(time_s) or time_s < 0:
        raise ValueError(f"the serialised FMU state's time {time_s!r} is not a finite, non-negative time")
    if not isinstance(variables, dict):
        raise ValueError("the serialised FMU state's variables are not a table of names")
    if not isinstance(initialised, bool):
        raise ValueError(f"the serialised FMU state's 'initialised' = {initialised!r} is not true or false")
    names = {v.name for v in slave.vars.values()}
    for name, value in variables.items():
        if name not in names:  # never an attribute of the slave's own (its log queue, its tables)
            raise ValueError(f"the serialised FMU state names '{name}', which is not a variable of this FMU")
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"the serialised FMU state's '{name}' = {value!r} is not finite")
    missing = sorted(names - set(variables))
    if missing:
        raise ValueError(f"the serialised FMU state lacks {len(missing)} of this FMU's variables ({missing[0]}, ...)")
    return time_s, variables, initialised


def real_io(slave, resources: str) -> tuple:
    """(input value references, output value references, whether each output follows the inputs
    within a step) of the FMU's Real inputs and outputs. The runtime keeps inputs set in step mode
    until the slave next needs them and serves outputs from the values the slave last returned, so
    it relies on exactly what the FMU declares: an output's ``dependencies`` in the ModelStructure
    of ``modelDescription.xml`` (beside ``resources``); one that lists an input, or declares no
    list (which means it depends on every known), follows the inputs. A host that extracted only
    ``resources`` and ``binaries`` (fmpy's ``simulate_fmu``) leaves no model description: then the
    slave's variables and its module's ``DIRECT_FEEDTHROUGH``, read as the build reads it to write
    the model description (a module without it has no output that follows an input)."""
    path = os.path.join(os.path.dirname(os.path.normpath(resources)), "modelDescription.xml")
    if os.path.isfile(path):
        import xml.etree.ElementTree as ET

        root = ET.parse(path).getroot()
        if root.get("fmiVersion", "").startswith("3."):
            return _real_io_3(root)
        variables = root.find("ModelVariables").findall("ScalarVariable")
        inputs = {k for k, v in enumerate(variables, 1) if v.get("causality") == "input"}
        real_inputs = [
            int(v.get("valueReference"))
            for v in variables
            if v.get("causality") == "input" and v.find("Real") is not None
        ]
        outputs, follows = [], []
        for unknown in root.findall("ModelStructure/Outputs/Unknown"):
            v = variables[int(unknown.get("index")) - 1]
            if v.find("Real") is None:
                continue
            listed = unknown.get("dependencies")
            outputs.append(int(v.get("valueReference")))
            follows.append(listed is None or any(int(k) in inputs for k in listed.split()))
        return tuple(real_inputs), tuple(outputs), tuple(follows)
    from pythonfmu import Fmi2Causality, Real

    declared = getattr(sys.modules.get(type(slave).__module__), "DIRECT_FEEDTHROUGH", {})
    reals = [(vr, v) for vr, v in sorted(slave.vars.items()) if isinstance(v, Real)]
    real_inputs = tuple(vr for vr, v in reals if v.causality == Fmi2Causality.input)
    outputs = [(vr, v.name) for vr, v in reals if v.causality == Fmi2Causality.output]
    follows = tuple(bool(declared.get(name)) for _, name in outputs)
    return real_inputs, tuple(vr for vr, _ in outputs), follows


def _real_io_3(root) -> tuple:
    """:func:`real_io` from an FMI 3.0 model description (``Float64`` variables, dependencies by
    value reference; the independent variable is neither an input nor an output)."""
    variables = list(root.find("ModelVariables"))
    inputs = {int(v.get("valueReference")) for v in variables if v.get("causality") == "input"}
    floats = {int(v.get("valueReference")) for v in variables if v.tag == "Float64"}
    real_inputs = tuple(sorted(inputs & floats, key=[int(v.get("valueReference")) for v in variables].index))
    outputs, follows = [], []
    for output in root.findall("ModelStructure/Output"):
        vr = int(output.get("valueReference"))
        if vr not in floats:
            continue
        listed = output.get("dependencies")
        outputs.append(vr)
        follows.append(listed is None or any(int(k) in inputs for k in listed.split()))
    return real_inputs, tuple(outputs), tuple(follows)
