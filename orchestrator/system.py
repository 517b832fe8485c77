"""The system description: FMU instances, parameter values and connections, as data.

The default vehicle is ``orchestrator/data/vehicle.toml``. A description lists its components in
the Gauss-Seidel order (each FMU is stepped after those whose fresh outputs it should see), the
connections as ``destination = source`` pairs of ``<instance>.<variable>``, and the instances whose
direct feedthrough forms an algebraic loop, which the master iterates within a step.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any


class SystemDescriptionError(ValueError):
    """A system description that cannot be run; the message names the culprit."""


class ConfigurationError(ValueError):
    """The run's configuration is wrong; found before any FMU starts, the message names what."""


@dataclass
class Component:
    name: str
    fmu: str
    """FMU name (``<fmu>.fmu`` in the FMU folder) or a path to an ``.fmu`` file."""
    parameters: dict[str, Any] = field(default_factory=dict)
    step_multiple: int = 1
    """The instance is stepped every ``step_multiple`` base steps, with that longer step."""
    period_s: float | None = None
    """If set, the instance's own step in seconds instead: it is stepped every
    ``round(period_s / base step)`` base steps, and at every base step when that is longer."""

    def multiple_at(self, base_step_s: float) -> int:
        """How many base steps of ``base_step_s`` one step of this instance spans: its period over
        the base step (every base step when the period is shorter). A period longer than the base
        step must be a whole number of base steps, so the instance keeps its period at any step."""
        if self.period_s is None:
            return self.step_multiple
        ratio = self.period_s / base_step_s
        if ratio > 1 and abs(ratio - round(ratio)) > 1e-6 * ratio:
            raise SystemDescriptionError(
                f"instance '{self.name}': its period {self.period_s:g} s is not a whole "
                f"number of {base_step_s:g} s steps; choose a step that divides it"
            )
        return max(1, round(ratio))


@dataclass
class SystemDescription:
    name: str
    components: list[Component]
    connections: dict[str, str]
    """destination ``instance.variable`` -> source ``instance.variable``."""
    algebraic_loop: list[str] = field(default_factory=list)
    description: str = ""
    topology: dict[str, Any] = field(default_factory=dict)
    """Which storage element closes the bus node and which sources sit behind converters
    (``figure``, ``label``, ``bus_element``, ``converters``); informative."""
    signals: dict[str, Any] = field(default_factory=dict)
    """Where this topology's quantities are, by role, where the wiring decides it (``bus_voltage``,
    ``converter_losses``, and any role whose FMU default does not hold): see :mod:`orchestrator.roles`."""
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    """``instance.variable`` -> (lowest, highest) physical value: outside it (or not finite) the run
    has diverged and the master stops it with an error naming the signal."""
    _roles: Any = field(default=None, init=False, repr=False, compare=False)
    """The roles :meth:`validate` found (a change of ``signals`` or instances is validated anew)."""

    @property
    def roles(self):
        """Role -> recorded column in this system (:class:`orchestrator.roles.Roles`), as
        :meth:`validate` found them (it runs when a description is loaded)."""
        if self._roles is None:
            from orchestrator.roles import Roles

            self._roles = Roles.of(self.signals, self.models())
        return self._roles

    def take_roles_of(self, shipped: SystemDescription) -> None:
        """Where ``shipped`` (a topology's description) records its quantities, its physical ranges
        and its topology, for this system of the same instances (an SSP carries none of them)."""
        self.signals, self.ranges, self.topology = dict(shipped.signals), dict(shipped.ranges), dict(shipped.topology)
        self.validate()

    def component_of(self, model: str):
        """The first instance of the FMU ``model`` (its file's stem, e.g. ``EMS``), or None."""
        return next((c for c in self.components if Path(c.fmu).stem == model), None)

    def models(self) -> dict[str, str]:
        """Instance name -> the FMU's model name."""
        return {c.name: Path(c.fmu).stem for c in self.components}

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise SystemDescriptionError(
            f"system '{self.name}' has no instance '{name}' (instances: {', '.join(c.name for c in self.components)})"
        )

    def set_parameter(self, instance: str, name: str, value: Any) -> None:
        self.component(instance).parameters[name] = value

    def copy(self) -> SystemDescription:
        return copy.deepcopy(self)

    def validate(self) -> None:
        names = [c.name for c in self.components]
        if len(set(names)) != len(names):
            raise SystemDescriptionError(f"system '{self.name}': duplicate instance names in {names}")
        for c in self.components:
            if not isinstance(c.step_multiple, int) or c.step_multiple < 1:
                raise SystemDescriptionError(
                    f"instance '{c.name}': step_multiple must be a whole number >= 1, got {c.step_multiple!r}"
                )
            if c.period_s is not None and not (isinstance(c.period_s, int | float) and 0 < c.period_s < math.inf):
                raise SystemDescriptionError(
                    f"instance '{c.name}': period_s must be a positive number of seconds, got {c.period_s!r}"
                )
        for dst, src in self.connections.items():
            for end in (dst, src):
                instance, _, variable = end.partition(".")
                if instance not in names or not variable:
                    raise SystemDescriptionError(
                        f"connection {src} -> {dst}: '{end}' is not <instance>.<variable> of this system"
                    )
        from orchestrator.roles import RoleError, Roles

        try:
            roles = Roles.of(self.signals, self.models())
        except RoleError as exc:
            raise SystemDescriptionError(f"system '{self.name}': {exc}") from None
        for column in [*roles.columns.values(), *(c for cs in roles.lists.values() for c in cs)]:
            if column.partition(".")[0] not in names:
                raise SystemDescriptionError(f"signals: '{column}' is not <instance>.<variable> of this system")
        for name in self.algebraic_loop:
            if name not in names:
                raise SystemDescriptionError(f"algebraic_loop names unknown instance '{name}'")
        for signal, bounds in self.ranges.items():
            instance, _, variable = signal.partition(".")
            if instance not in names or not variable:
                raise SystemDescriptionError(f"ranges: '{signal}' is not <instance>.<variable> of this system")
            if (
                not isinstance(bounds, list | tuple)
                or len(bounds) != 2
                or not all(isinstance(b, int | float) and math.isfinite(b) for b in bounds)
                or bounds[0] >= bounds[1]
            ):
                raise SystemDescriptionError(
                    f"ranges: '{signal}' needs [lowest, highest], two finite numbers in "
                    f"increasing order, got {bounds!r}"
                )
        self._roles = roles


def _from_dict(raw: dict) -> SystemDescription:
    components = [
        Component(
            name=c["name"],
            fmu=c["fmu"],
            parameters=dict(c.get("parameters", {})),
            step_multiple=c.get("step_multiple", 1),
            period_s=c.get("period_s"),
        )
        for c in raw["components"]
    ]
    system = SystemDescription(
        name=raw.get("name", "system"),
        components=components,
        connections=dict(raw.get("connections", {})),
        algebraic_loop=list(raw.get("algebraic_loop", [])),
        description=raw.get("description", ""),
        topology=dict(raw.get("topology", {})),
        signals=dict(raw.get("signals", {})),
        ranges={k: tuple(v) if isinstance(v, list) else v for k, v in raw.get("ranges", {}).items()},
    )
    system.validate()
    return system


TOPOLOGIES = {
    "uc_on_bus": "vehicle.toml",
    "battery_on_bus": "topologies/battery_on_bus.toml",
    "fully_active": "topologies/fully_active.toml",
}
"""The thesis's three topologies (Sec. 4.4.4): its selected one (Fig. II-6), the vehicle; the battery
on the bus (Fig. II-5); every source behind a converter (Fig. II-4)."""


def load_system(path: str | Path | None = None, topology: str = "uc_on_bus") -> SystemDescription:
    """A system description from a TOML file, or the shipped description of ``topology``."""
    if path is None:
        if topology not in TOPOLOGIES:
            raise SystemDescriptionError(f"unknown topology '{topology}'; valid: {', '.join(TOPOLOGIES)}")
        text = resources.files("orchestrator.data").joinpath(TOPOLOGIES[topology]).read_text()
    else:
        text = Path(path).read_text(encoding="utf-8")
    return _from_dict(tomllib.loads(text))


def vehicle_roles():
    """The roles of the vehicle (``orchestrator/data/vehicle.toml``, Fig. II-6):
    :class:`orchestrator.roles.Roles`."""
    return load_system().roles


def shipped_topology(system: SystemDescription) -> str | None:
    """The shipped topology whose instances (names and FMU models) and connections ``system`` has,
    or None: an SSP carries no ``[signals]`` or ``[ranges]``, so a run takes them from the topology
    it is (two topologies can share their instances and differ in their wiring only)."""
    for name in TOPOLOGIES:
        shipped = load_system(topology=name)
        if shipped.models() == system.models() and shipped.connections == system.connections:
            return name
    return None


def tuned_parameters(battery_control: str) -> dict[str, float]:
    """The tuned preset of a battery controller, or nothing for a name the Converters FMU will
    refuse with its own message."""
    from components.converters import BATTERY_CONTROLS, TUNED_PRESET_FILE, load_tuned_preset

    if battery_control not in BATTERY_CONTROLS:
        return {}
    try:
        return load_tuned_preset(battery_control)
    except FileNotFoundError:
        raise SystemDescriptionError(
            f"the tuned controller presets ({TUNED_PRESET_FILE}) are missing: "
            "reinstall the package or run controller-study --install"
        ) from None


def vehicle_system(
    cycle: str = "udds",
    ems: str = "flc",
    battery_control: str = "wnn_pi",
    overrides: dict[str, Any] | None = None,
    tuned: bool = True,
    topology: str = "uc_on_bus",
    converter_efficiency: float | None = None,
    fmu_dir: Path | None = None,
) -> SystemDescription:
    """The vehicle (in ``topology``, default the selected one) with the run's selectors set;
    ``overrides`` maps ``instance.parameter`` to a value; ``converter_efficiency`` replaces every
    converter's datasheet efficiency; an MPC with the preview predictor and no ``preview_cycle``
    of its own is given ``cycle`` (the perfect-preview bound). With ``fmu_dir``, every parameter
    is then checked against the FMUs there (:func:`check_parameters`).

    The battery controller runs with its tuned preset (the controller study's, shipped as
    ``components/data/battery_control_tuned.toml``), its values set as the converters' parameters
    so that an override of one of them is simply that parameter's value (a value the description
    itself sets stays: the battery-on-bus topology keeps the pair's BAT half idle); with ``tuned=False`` it
    runs with the FMU's own defaults (the untuned design), as the tuner starts from."""
    system = load_system(topology=topology)
    system.set_parameter("drive_cycle", "cycle", str(cycle))
    system.set_parameter("ems", "strategy", ems)
    system.set_parameter("converters", "battery_control", battery_control)
    described = dict(system.component("converters").parameters)
    for name, value in (tuned_parameters(battery_control) if tuned else {}).items():
        if name not in described:  # a value the topology's description sets itself stays
            system.set_parameter("converters", name, value)
    for key, value in (overrides or {}).items():
        instance, _, name = key.partition(".")
        if not name:
            raise SystemDescriptionError(f"override '{key}' must be <instance>.<parameter>")
        system.set_parameter(instance, name, value)
    if converter_efficiency is not None:
        for component in system.components:
            if Path(component.fmu).stem in CONVERTER_FMUS:
                component.parameters["efficiency"] = converter_efficiency
    _give_the_preview(system, str(cycle))
    if fmu_dir is not None:
        check_parameters(system, Path(fmu_dir))
    return system


CONVERTER_FMUS = ("Converters", "StorageConverter")
"""The FMUs whose ``efficiency`` parameter ``converter_efficiency`` sets."""


def _give_the_preview(system: SystemDescription, cycle_source: str) -> None:
    from components.ems.mpc import DEFAULT_PREDICTOR

    ems = system.component_of("EMS")
    if ems is None or ems.parameters.get("strategy") != "mpc":
        return
    if ems.parameters.get("mpc_predictor", DEFAULT_PREDICTOR) == "preview" and not ems.parameters.get("preview_cycle"):
        ems.parameters["preview_cycle"] = cycle_source


def check_parameters(system: SystemDescription, fmu_dir: Path) -> None:
    """Every parameter value of the system (the description's, the selectors', ``--set``'s) against
    the FMU that takes it: the name must be a parameter of that FMU and the value of its type (an
    Integer a whole number, a Real a finite number). Ranges are the FMUs' own checks, made when
    they initialise, before the first step."""
    import difflib
    import math

    from fmpy import read_model_description

    from orchestrator.exchange.fmi_types import kind

    for component in system.components:
        path = Path(component.fmu) if component.fmu.endswith(".fmu") else Path(fmu_dir) / f"{component.fmu}.fmu"
        if not path.is_file():
            continue  # the master names a missing FMU
        variables = {v.name: v for v in read_model_description(str(path)).modelVariables}
        for name, value in component.parameters.items():
            where = f"{component.name}.{name}"
            var = variables.get(name)
            if var is None or var.causality != "parameter":
                parameters = [n for n, v in variables.items() if v.causality == "parameter"]
                close = difflib.get_close_matches(name, parameters, n=3)
                hint = f"; did you mean {', '.join(close)}?" if close else ""
                raise ConfigurationError(f"'{where}' is not a parameter of {path.name}{hint}")
            if kind(var) in ("Real", "Integer"):
                if isinstance(value, bool) or not isinstance(value, int | float):
                    try:
                        value = float(value)
                    except (TypeError, ValueError):
                        raise ConfigurationError(f"'{where}' = {value!r}: a number is needed ({kind(var)})") from None
                if not math.isfinite(value):
                    raise ConfigurationError(f"'{where}' = {value!r}: must be finite")
                if kind(var) == "Integer" and float(value) != int(value):
                    raise ConfigurationError(f"'{where}' = {value!r}: an Integer parameter needs a whole number")
                if kind(var) == "Integer" and not -(2**31) <= int(value) < 2**31:
                    raise ConfigurationError(
                        f"'{where}' = {value!r}: an Integer parameter is a 32-bit integer (-2^31 to 2^31 - 1)"
                    )
            elif kind(var) == "Boolean" and not isinstance(value, bool | int | float):
                raise ConfigurationError(f"'{where}' = {value!r}: a Boolean parameter needs true or false (1 or 0)")
