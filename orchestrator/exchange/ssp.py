"""The vehicle as an SSP 1.0 package (System Structure and Parameterization): out and in.

An ``.ssp`` is a zip archive holding ``SystemStructure.ssd`` and the FMUs under ``resources/``.
The SSD written here carries

- one ``ssd:Component`` per instance, in the Gauss-Seidel order of the system description, with a
  connector for every input, output and parameter of its FMU (units included) and an inline
  ``ssd:ParameterBinding`` that sets *every* parameter: the run's selectors and overrides, and the
  FMU's own start value for the rest, so the file alone says how the vehicle is parameterised;
- the connections (output -> input);
- a ``ssd:DefaultExperiment`` with the stop time and, as an Open Simulation Platform annotation,
  the fixed base step (``osp:FixedStepAlgorithm``) and each multi-rate instance's step
  (``osp:StepSizeHint``), which libcosim applies;
- an annotation of type ``org.fchev.master`` naming the instances of the bus's algebraic loop, which
  only this project's master uses (other masters ignore it and exchange the loop once per step).

:func:`read_ssp` turns such a file (or any SSP 1.0 file within the same subset: FMU components,
inline or ``.ssv`` parameter bindings, connections without transformations) back into a
:class:`SystemDescription` whose FMUs point into the extracted archive, plus its experiment.
"""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fmpy import read_model_description

from orchestrator.exchange.fmi_types import kind
from orchestrator.exchange.units import unit_element
from orchestrator.system import Component, SystemDescription, SystemDescriptionError

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "https://open-simulation-platform.com/SSP/1.0"
FCHEV = "urn:fchev-cosim:ssp:master:1.0"
OSP_ANNOTATION = "com.opensimulationplatform"
MASTER_ANNOTATION = "org.fchev.master"
FMU_TYPE = "application/x-fmu-sharedlibrary"
SSD_NAME = "SystemStructure.ssd"

# libcosim reads the file with literal prefixes ("ssd:Component", "osp:StepSizeHint"), so the
# prefixes are part of the format in practice.
for _prefix, _uri in (("ssd", SSD), ("ssc", SSC), ("ssv", SSV), ("osp", OSP), ("fchev", FCHEV)):
    ET.register_namespace(_prefix, _uri)


class SspError(SystemDescriptionError):
    """An SSP file that cannot be read or run; the message names the file and the element."""


@dataclass(frozen=True)
class SspExperiment:
    """What the SSD's DefaultExperiment says; None where it says nothing."""

    start_time_s: float = 0.0
    stop_time_s: float | None = None
    step_s: float | None = None


def _q(namespace: str, tag: str) -> str:
    return f"{{{namespace}}}{tag}"


def _format(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


TYPES = ("Real", "Integer", "Boolean", "String")
"""The FMI types an SSP connector and parameter value here can have (the FMUs have no others)."""


def _coerce(fmi_type: str, value: Any, where: str) -> Any:
    try:
        if fmi_type == "Real":
            return float(value)
        if fmi_type == "Integer":
            if isinstance(value, float) and not value.is_integer():
                raise ValueError(value)
            return int(value)
        if fmi_type == "Boolean":
            if isinstance(value, str):
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(value)
                return value.lower() in ("true", "1")
            return bool(value)
        return str(value)
    except (TypeError, ValueError):
        raise SspError(f"{where}: value {value!r} is not a valid {fmi_type}") from None


def written_here(path: Path) -> bool:
    """Whether ``path`` is an SSP this tool wrote (its system structure carries this master's
    annotation namespace)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return FCHEV.encode() in archive.read(SSD_NAME)
    except (OSError, KeyError, zipfile.BadZipFile):
        return False


def check_output(out: Path) -> None:
    """Refuse an ``out`` that would replace something this tool did not write: a link, or a file
    that is not one of its SSPs (an SSP it wrote is replaced whole)."""
    if out.is_symlink():
        raise SspError(f"--out {out} is a link; give the path of the file itself")
    if out.exists() and not (out.is_file() and written_here(out)):
        raise SspError(
            f"--out {out} exists and is not an SSP this tool wrote; it is left as it is: remove it or give another path"
        )


def write_ssp(
    system: SystemDescription, fmu_dir: str | Path, out: str | Path, step_s: float, stop_time_s: float | None = None
) -> Path:
    """Write ``system`` with its FMUs (found in ``fmu_dir``, or at a component's ``.fmu`` path)
    as the SSP ``out``; ``step_s`` is the base communication step recorded for other masters. The
    archive is written to a temporary file beside ``out`` and renamed into place, so that ``out``
    is either the earlier file whole or the new one; a file this tool did not write is never
    replaced (:func:`check_output`)."""
    system.validate()
    check_output(Path(out))
    if step_s <= 0:
        raise SspError(f"step {step_s} s must be positive")
    fmu_dir, out = Path(fmu_dir), Path(out)
    fmus: dict[str, Path] = {}
    for c in system.components:
        path = Path(c.fmu) if c.fmu.endswith(".fmu") else fmu_dir / f"{c.fmu}.fmu"
        if not path.is_file():
            raise SspError(f"instance '{c.name}': FMU {path} not found (build the FMUs with python build_fmus.py)")
        fmus[c.name] = path.resolve()
    archived: dict[Path, str] = {}  # one copy of each FMU file, under a name of its own
    for name, path in fmus.items():
        if path not in archived:
            taken = path.name in archived.values()
            archived[path] = f"resources/{name + '_' if taken else ''}{path.name}"
    descriptions = {name: read_model_description(str(path)) for name, path in fmus.items()}

    root = ET.Element(_q(SSD, "SystemStructureDescription"), name=system.name, version="1.0")
    ssd_system = ET.SubElement(root, _q(SSD, "System"), name=system.name)
    if system.description:
        ssd_system.set("description", system.description)
    elements = ET.SubElement(ssd_system, _q(SSD, "Elements"))
    units: set[str] = set()
    for c in system.components:
        elements.append(_component(c, archived[fmus[c.name]], descriptions[c.name], step_s, units, system.name))
    connections = ET.SubElement(ssd_system, _q(SSD, "Connections"))
    for dst, src in system.connections.items():
        ends = []
        for end, causality in ((src, "output"), (dst, "input")):
            instance, _, variable = end.partition(".")
            found = next((v for v in descriptions[instance].modelVariables if v.name == variable), None)
            if found is None or found.causality != causality:
                raise SspError(f"connection {src} -> {dst}: '{end}' is not an {causality} of {fmus[instance].name}")
            ends.append((instance, variable))
        ET.SubElement(
            connections,
            _q(SSD, "Connection"),
            startElement=ends[0][0],
            startConnector=ends[0][1],
            endElement=ends[1][0],
            endConnector=ends[1][1],
        )
    if system.algebraic_loop:
        annotation = _annotation(ssd_system, MASTER_ANNOTATION)
        ET.SubElement(annotation, _q(FCHEV, "AlgebraicLoop"), instances=" ".join(system.algebraic_loop))
    if units:
        unit_list = ET.SubElement(root, _q(SSD, "Units"))
        for unit in sorted(units):
            unit_list.append(unit_element(unit, _q(SSC, "Unit"), _q(SSC, "BaseUnit")))
    experiment = ET.SubElement(root, _q(SSD, "DefaultExperiment"), startTime="0.0")
    if stop_time_s is not None:
        experiment.set("stopTime", repr(float(stop_time_s)))
    algorithm = ET.SubElement(_annotation(experiment, OSP_ANNOTATION), _q(OSP, "Algorithm"))
    ET.SubElement(algorithm, _q(OSP, "FixedStepAlgorithm"), baseStepSize=repr(float(step_s)))
    ET.indent(root)

    out.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent)
    partial = Path(name)
    try:
        with open(handle, "wb") as stream, zipfile.ZipFile(stream, "w", zipfile.ZIP_DEFLATED) as archive:
            archive.writestr(SSD_NAME, ET.tostring(root, encoding="UTF-8", xml_declaration=True))
            archive.writestr(f"resources/{system.name}.ssv", _system_parameter_set(root, system.name))
            for path, name in archived.items():
                archive.write(path, name, compress_type=zipfile.ZIP_STORED)
        check_output(out)  # nothing else took the name meanwhile
        partial.replace(out)
    finally:
        partial.unlink(missing_ok=True)
    return out


def _annotation(parent: ET.Element, kind: str) -> ET.Element:
    annotations = ET.SubElement(parent, _q(SSD, "Annotations"))
    return ET.SubElement(annotations, _q(SSC, "Annotation"), type=kind)


def _component(c: Component, source: str, md, step_s: float, units: set[str], set_name: str) -> ET.Element:
    """The ssd:Component of one instance: a connector per input, output and parameter, and one
    inline binding with a value for every parameter (set in the system, else the FMU's start)."""
    element = ET.Element(_q(SSD, "Component"), name=c.name, type=FMU_TYPE, source=source)
    connectors = ET.SubElement(element, _q(SSD, "Connectors"))
    declared = {v.name for v in md.modelVariables if v.causality == "parameter"}
    if unknown := set(c.parameters) - declared:
        raise SspError(f"instance '{c.name}': no parameter {', '.join(sorted(unknown))} in {source}")
    values = []
    for v in md.modelVariables:
        if v.causality not in ("input", "output", "parameter"):
            continue
        value_kind = kind(v)  # SSP 1.0's connector types are FMI 2.0's, whatever the FMU's version
        if value_kind not in TYPES:
            raise SspError(f"instance '{c.name}': {v.name} has type {v.type}, which the export does not handle")
        connector = ET.SubElement(connectors, _q(SSD, "Connector"), name=v.name, kind=v.causality)
        if v.description:
            connector.set("description", v.description)
        typed = ET.SubElement(connector, _q(SSC, value_kind))
        unit = v.unit if value_kind == "Real" else None
        if unit:
            typed.set("unit", unit)
            units.add(unit)
        if v.causality == "parameter":
            value = _coerce(value_kind, c.parameters.get(v.name, v.start), f"instance '{c.name}' parameter {v.name}")
            values.append((v, unit, value))
    binding = ET.SubElement(ET.SubElement(element, _q(SSD, "ParameterBindings")), _q(SSD, "ParameterBinding"))
    # every component's set carries the system's name: ecos applies one named set
    # (``ecos simulate --parameterSet <system>``), and so gets all of them
    parameter_set = ET.SubElement(
        ET.SubElement(binding, _q(SSD, "ParameterValues")), _q(SSV, "ParameterSet"), version="1.0", name=set_name
    )
    parameters = ET.SubElement(parameter_set, _q(SSV, "Parameters"))
    for v, unit, value in values:
        typed = ET.SubElement(
            ET.SubElement(parameters, _q(SSV, "Parameter"), name=v.name), _q(SSV, kind(v)), value=_format(value)
        )
        if unit:
            typed.set("unit", unit)
    if c.multiple_at(step_s) != 1:
        ET.SubElement(
            _annotation(element, OSP_ANNOTATION), _q(OSP, "StepSizeHint"), value=repr(step_s * c.multiple_at(step_s))
        )
    return element


def _system_parameter_set(root: ET.Element, name: str) -> bytes:
    """Every component's parameters in one ``.ssv``, named ``<instance>.<parameter>``: the form
    fmpy's ``simulate_ssp(..., parameter_set=read_ssv(ssp, 'resources/<system>.ssv'))`` applies (it
    ignores inline bindings). The SSD itself does not reference it."""
    out = ET.Element(_q(SSV, "ParameterSet"), version="1.0", name=name)
    parameters = ET.SubElement(out, _q(SSV, "Parameters"))
    for component in root.iter(_q(SSD, "Component")):
        for parameter in component.iter(_q(SSV, "Parameter")):
            full_name = f"{component.get('name')}.{parameter.get('name')}"
            copy = ET.SubElement(parameters, _q(SSV, "Parameter"), name=full_name)
            copy.extend(list(parameter))
    ET.indent(out)
    return ET.tostring(out, encoding="UTF-8", xml_declaration=True)


# -- reading --------------------------------------------------------------------------------------


def _parse_xml(source, where: str) -> ET.Element:
    """The root of an SSP's XML file (a path or an open file), refusing a document type
    declaration (an SSD or SSV needs none; entities could expand without bound) and naming the
    file and the line of a syntax error."""
    try:
        data = source.read() if hasattr(source, "read") else Path(source).read_bytes()
    except OSError as exc:
        raise SspError(f"{where} cannot be read ({exc.strerror})") from None
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise SspError(f"{where} declares a document type or entities; an SSP's XML files take none")
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        line, column = exc.position
        raise SspError(
            f"{where} is not well-formed XML (line {line}, column {column + 1}: {str(exc).split(':')[0]})"
        ) from None


def _inside(folder: Path, source: str, where: str, what: str) -> Path:
    """``source`` (a path relative to the SSP's root) within the unpacked ``folder``; a source
    that resolves outside it (``..``, an absolute path, a link) is refused."""
    path = (folder / source).resolve()
    if not path.is_relative_to(folder.resolve()):
        raise SspError(f"{where}: {what} '{source}' lies outside the SSP; an SSP's sources are paths inside it")
    return path


MAX_SSP_ENTRIES = 10_000
MAX_SSP_UNPACKED_BYTES = 2**30
"""What an SSP may unpack to: the vehicle's (its SSD and seven FMUs, each with the interpreter it
carries) is 8 entries of 28 MiB; an archive of a few MB that unpacks to gigabytes is refused before
anything is written."""


def unpack_ssp(path: str | Path) -> Path:
    """The folder holding the SSD: ``path`` itself for a folder, else a fresh extraction of the
    archive in a scratch folder (:mod:`orchestrator.scratch`: removed when the process exits, or by
    the next process when it was killed)."""
    path = Path(path)
    if path.is_dir():
        return path
    _check_archive(path)
    with zipfile.ZipFile(path) as archive:
        entries = archive.infolist()
        total = sum(info.file_size for info in entries)
        if len(entries) > MAX_SSP_ENTRIES or total > MAX_SSP_UNPACKED_BYTES:
            biggest = max(entries, key=lambda info: info.file_size)
            raise SspError(
                f"{path}: {len(entries)} entries of {total / 2**20:.0f} MiB unpacked (the largest, {biggest.filename}, "
                f"{biggest.file_size / 2**20:.0f} MiB); an SSP of this tool's is read up to {MAX_SSP_ENTRIES} entries "
                f"and {MAX_SSP_UNPACKED_BYTES // 2**30} GiB"
            )
    from orchestrator.scratch import scratch_folder

    folder = scratch_folder(f"{path.stem}_ssp")
    with zipfile.ZipFile(path) as archive:
        archive.extractall(folder)
        for name in archive.namelist():
            if name.lower().endswith(".fmu") and not zipfile.is_zipfile(Path(folder) / name):
                raise SspError(f"{path}: {name} is not an FMU (not a zip archive)")
    return Path(folder)


def _check_archive(path: Path) -> None:
    """Raise SspError unless ``path`` is a zip archive holding an SSD."""
    if not path.is_file():
        raise SspError(f"SSP file {path} not found")
    if not zipfile.is_zipfile(path):
        raise SspError(f"{path} is not an SSP archive (a zip file with {SSD_NAME})")
    with zipfile.ZipFile(path) as archive:
        if SSD_NAME not in archive.namelist():
            raise SspError(f"{path} holds no {SSD_NAME}")


def _value(typed: ET.Element, where: str) -> Any:
    kind = typed.tag.rsplit("}", 1)[-1]
    raw = typed.get("value")
    if raw is None:
        raise SspError(f"{where}: no value attribute")
    return _coerce(kind, raw, where)


@dataclass(frozen=True)
class _Given:
    """A parameter value as an SSP states it: the value, its type and the unit it is in."""

    value: Any
    kind: str
    unit: str | None


def _parameter_set(element: ET.Element, where: str) -> dict[str, _Given]:
    values = {}
    for parameter in element.iterfind(f"{_q(SSV, 'Parameters')}/{_q(SSV, 'Parameter')}"):
        name = parameter.get("name")
        typed = next(iter(parameter), None)
        if not name or typed is None:
            raise SspError(f"{where}: a Parameter without a name or a typed value")
        kind_ = typed.tag.rsplit("}", 1)[-1]
        values[name] = _Given(_value(typed, f"{where} parameter {name}"), kind_, typed.get("unit") or None)
    return values


def _ssd_units(root: ET.Element) -> dict[str, tuple[dict[str, int], float, float]]:
    """The units an SSD defines (``ssd:Units``): name -> (SI base-unit exponents, factor, offset)."""
    units = {}
    for unit in root.iterfind(f"{_q(SSD, 'Units')}/{_q(SSC, 'Unit')}"):
        base = unit.find(_q(SSC, "BaseUnit"))
        attributes = dict(base.attrib) if base is not None else {}
        try:
            factor = float(attributes.pop("factor", 1.0))
            offset = float(attributes.pop("offset", 0.0))
            exponents = {k: int(v) for k, v in attributes.items() if int(v) != 0}
        except ValueError:
            raise SspError(f"unit '{unit.get('name')}': a BaseUnit attribute is not a number") from None
        units[unit.get("name")] = (exponents, factor, offset)
    return units


def _checked_parameters(given: dict[str, _Given], md, units: dict, where: str) -> dict[str, Any]:
    """The values of ``given`` as the FMU takes them: each a parameter or input of the FMU, of its
    type, and in its unit (converted when the SSP states another unit of the same quantity);
    anything else is an SspError naming the parameter."""
    from orchestrator.exchange.fmi_types import kind
    from orchestrator.exchange.units import UNITS

    variables = {v.name: v for v in md.modelVariables}
    known = {**UNITS, **units}
    values = {}
    for name, g in given.items():
        variable = variables.get(name)
        if variable is None or variable.causality not in ("parameter", "input"):
            raise SspError(f"{where} parameter {name}: not a parameter of the FMU")
        expected = kind(variable)
        if g.kind != expected and not (g.kind == "Integer" and expected == "Real"):
            raise SspError(f"{where} parameter {name}: a {g.kind} value for the FMU's {expected}")
        declared = getattr(variable, "unit", None) or (variable.declaredType.unit if variable.declaredType else None)
        if g.unit is None or expected != "Real" or g.unit == (declared or "1"):
            values[name] = g.value
            continue
        if g.unit not in known or (declared or "1") not in known:
            raise SspError(f"{where} parameter {name}: unit '{g.unit}' is defined neither in the SSP nor here")
        (exp_given, f_given, o_given), (exp_fmu, f_fmu, o_fmu) = known[g.unit], known[declared or "1"]
        if exp_given != exp_fmu:
            raise SspError(
                f"{where} parameter {name}: unit '{g.unit}' is not a unit of what the FMU takes in '{declared}'"
            )
        values[name] = ((float(g.value) * f_given + o_given) - o_fmu) / f_fmu
    return values


def _bindings(component: ET.Element, folder: Path, where: str) -> dict[str, _Given]:
    values: dict[str, _Given] = {}
    for binding in component.iterfind(f"{_q(SSD, 'ParameterBindings')}/{_q(SSD, 'ParameterBinding')}"):
        if binding.get("prefix"):
            raise SspError(f"{where}: ParameterBinding prefixes are not supported")
        if binding.find(_q(SSD, "ParameterMapping")) is not None:
            raise SspError(f"{where}: ParameterMapping (.ssm) is not supported; bind the parameters by their names")
        source = binding.get("source")
        if source:
            ssv_path = _inside(folder, source, where, "parameter file")
            if not ssv_path.is_file():
                raise SspError(f"{where}: parameter file {source} not found in the SSP")
            parameter_set = _parse_xml(ssv_path, f"{where}: parameter file {source}")
            if parameter_set.tag != _q(SSV, "ParameterSet"):
                raise SspError(f"{where}: parameter file {source} is not an SSP 1.0 parameter set (ssv:ParameterSet)")
        else:
            parameter_set = binding.find(f"{_q(SSD, 'ParameterValues')}/{_q(SSV, 'ParameterSet')}")
            if parameter_set is None:
                continue
        values.update(_parameter_set(parameter_set, where))
    return values


def _ssd_root(ssd_path, path: str | Path) -> ET.Element:
    root = _parse_xml(ssd_path, f"{path}: {SSD_NAME}")
    if root.tag != _q(SSD, "SystemStructureDescription"):
        raise SspError(f"{path}: {SSD_NAME} is not an SSP 1.0 system structure description")
    return root


def _experiment(root: ET.Element) -> SspExperiment:
    default = root.find(_q(SSD, "DefaultExperiment"))
    if default is None:
        return SspExperiment()
    fixed = default.find(f".//{_q(OSP, 'FixedStepAlgorithm')}")

    def number(text: str | None, what: str, positive: bool) -> float | None:
        if text is None or text == "":
            return None
        try:
            value = float(text)
        except ValueError:
            raise SspError(f"DefaultExperiment {what}={text!r} is not a number") from None
        if not math.isfinite(value) or (positive and value <= 0) or value < 0:
            raise SspError(
                f"DefaultExperiment {what}={text!r} must be a finite{' positive' if positive else ''} number of seconds"
            )
        return value

    start = number(default.get("startTime", "0.0"), "startTime", False)
    if start:
        raise SspError(
            f"DefaultExperiment startTime={default.get('startTime')!r}: this project's masters start at "
            "0 s, where the drive cycle starts; give startTime 0"
        )
    return SspExperiment(
        start,
        number(default.get("stopTime"), "stopTime", True),
        number(fixed.get("baseStepSize") if fixed is not None else None, "baseStepSize", True),
    )


def read_experiment(path: str | Path) -> SspExperiment:
    """The experiment an SSP states, read from its SSD alone (nothing is extracted)."""
    path = Path(path)
    if path.is_dir():
        return _experiment(_ssd_root(path / SSD_NAME, path))
    _check_archive(path)
    with zipfile.ZipFile(path) as archive, archive.open(SSD_NAME) as ssd:
        return _experiment(_ssd_root(ssd, path))


def instance_names(path: str | Path) -> list[str]:
    """The names of an SSP's (file or unpacked folder) component instances, read from its SSD alone."""
    path = Path(path)
    if path.is_dir():
        root = _ssd_root(path / SSD_NAME, path)
    else:
        _check_archive(path)
        with zipfile.ZipFile(path) as archive, archive.open(SSD_NAME) as ssd:
            root = _ssd_root(ssd, path)
    return [c.get("name") for c in root.iter(_q(SSD, "Component"))]


def parameter_set_names(path: str | Path) -> list[str]:
    """The names of the inline parameter sets of an SSP's components, in order, once each (an SSP
    written here has one: the system's name)."""
    path = Path(path)
    _check_archive(path)
    with zipfile.ZipFile(path) as archive, archive.open(SSD_NAME) as ssd:
        root = _ssd_root(ssd, path)
    names = [s.get("name") for s in root.iter(_q(SSV, "ParameterSet")) if s.get("name")]
    return list(dict.fromkeys(names))


def _fmu_model_description(fmu: Path, where: str):
    """The FMU's model description, and that it holds a co-simulation binary for this platform."""
    import platform

    with zipfile.ZipFile(fmu) as archive:
        names = set(archive.namelist())
    if "modelDescription.xml" not in names:
        raise SspError(f"{where}: FMU {fmu.name} holds no modelDescription.xml")
    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # fmpy's own exceptions for a model description it cannot read
        raise SspError(f"{where}: FMU {fmu.name} has an unreadable modelDescription.xml ({exc})") from None
    if md.coSimulation is None:
        raise SspError(f"{where}: FMU {fmu.name} is not a co-simulation FMU")
    system = platform.system()
    fmi3 = md.fmiVersion.startswith("3.")  # FMI 3.0 names a platform by its tuple
    folders = (
        {"Linux": "x86_64-linux", "Windows": "x86_64-windows", "Darwin": "x86_64-darwin"}
        if fmi3
        else {"Linux": "linux64", "Windows": "win64", "Darwin": "darwin64"}
    )
    folder = folders.get(system, folders["Linux"])
    suffix = {"Windows": ".dll", "Darwin": ".dylib"}.get(system, ".so")
    binary = f"binaries/{folder}/{md.coSimulation.modelIdentifier}{suffix}"
    if binary not in names:
        raise SspError(f"{where}: FMU {fmu.name} has no binary for this platform ({binary})")
    return md


def signal_kinds(path: str | Path, signals) -> dict[str, str]:
    """The type (``Real``, ``Integer``, ``Boolean``, ...) of each of ``signals`` (``instance.variable``)
    in the SSP's FMUs; a signal no FMU has is left out."""
    system, _ = read_ssp(path)
    wanted, kinds = set(signals), {}
    for component in system.components:
        for v in read_model_description(component.fmu).modelVariables:
            if f"{component.name}.{v.name}" in wanted:
                kinds[f"{component.name}.{v.name}"] = kind(v)
    return kinds


def read_ssp(path: str | Path) -> tuple[SystemDescription, SspExperiment]:
    """The system described by an SSP file or unpacked folder, with its FMUs extracted, and the
    experiment its SSD states."""
    folder = unpack_ssp(path)
    root = _ssd_root(folder / SSD_NAME, path)
    ssd_system = root.find(_q(SSD, "System"))
    if ssd_system is None:
        raise SspError(f"{path}: no ssd:System")
    experiment = _experiment(root)
    units = _ssd_units(root)

    components, connectors = [], {}
    for element in ssd_system.iterfind(f"{_q(SSD, 'Elements')}/*"):
        name = element.get("name")
        where = f"{path}: component '{name}'"
        if element.tag != _q(SSD, "Component"):
            raise SspError(f"{where}: only FMU components are supported, not {element.tag.rsplit('}', 1)[-1]}")
        if element.get("type", FMU_TYPE) != FMU_TYPE:
            raise SspError(f"{where}: type {element.get('type')} is not an FMU")
        source = element.get("source")
        fmu = _inside(folder, source, where, "FMU") if source else None
        if fmu is None or not fmu.is_file():
            raise SspError(f"{where}: FMU {source} not found in the SSP")
        md = _fmu_model_description(fmu, where)
        period = None
        hint = element.find(f"{_q(SSD, 'Annotations')}/{_q(SSC, 'Annotation')}/{_q(OSP, 'StepSizeHint')}")
        if hint is not None:  # the instance's own period in seconds, whatever base step the run uses
            if experiment.step_s is None:
                raise SspError(f"{where}: a StepSizeHint needs the base step of the DefaultExperiment")
            try:
                period = float(hint.get("value"))
            except (TypeError, ValueError):
                raise SspError(f"{where}: StepSizeHint value {hint.get('value')!r} is not a number") from None
            ratio = period / experiment.step_s
            if not math.isfinite(period) or period <= 0 or abs(ratio - max(1, round(ratio))) > 1e-9 * max(1.0, ratio):
                raise SspError(
                    f"{where}: step {hint.get('value')} s is not a multiple of the base step {experiment.step_s} s"
                )
        parameters = _checked_parameters(_bindings(element, folder, where), md, units, where)
        components.append(Component(name=name, fmu=str(fmu), parameters=parameters, period_s=period))
        connectors[name] = {c.get("name") for c in element.iterfind(f"{_q(SSD, 'Connectors')}/{_q(SSD, 'Connector')}")}
        declared = {v.name for v in md.modelVariables}
        unknown = sorted(connectors[name] - declared)
        if unknown:
            raise SspError(f"{where}: connector '{unknown[0]}' is not a variable of {Path(str(fmu)).name}")

    connections = {}
    for connection in ssd_system.iterfind(f"{_q(SSD, 'Connections')}/{_q(SSD, 'Connection')}"):
        src = f"{connection.get('startElement')}.{connection.get('startConnector')}"
        dst = f"{connection.get('endElement')}.{connection.get('endConnector')}"
        for element_name, connector_name in (
            (connection.get("startElement"), connection.get("startConnector")),
            (connection.get("endElement"), connection.get("endConnector")),
        ):
            if connector_name not in connectors.get(element_name, ()):
                raise SspError(
                    f"{path}: connection {src} -> {dst}: component '{element_name}' declares no "
                    f"connector '{connector_name}'"
                )
        if len(connection):
            raise SspError(f"{path}: connection {src} -> {dst}: transformations are not supported")
        if dst in connections:
            raise SspError(f"{path}: input {dst} is connected twice")
        connections[dst] = src

    loop = ssd_system.find(f"{_q(SSD, 'Annotations')}/{_q(SSC, 'Annotation')}/{_q(FCHEV, 'AlgebraicLoop')}")
    system = SystemDescription(
        name=ssd_system.get("name", root.get("name", "system")),
        components=components,
        connections=connections,
        algebraic_loop=loop.get("instances", "").split() if loop is not None else [],
        description=ssd_system.get("description", ""),
    )
    try:
        system.validate()
    except SystemDescriptionError as exc:
        raise SspError(f"{path}: {exc}") from None
    return system, experiment
