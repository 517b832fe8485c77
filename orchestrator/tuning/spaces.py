"""The parameter spaces the tuner searches (SYSTEM.md 6): names of Converters FMU parameters and
their bounds. The upper bounds of the proportional gains respect the sampled ESR bound of the
voltage loops (docs/control.md): beyond about 80 A/V the bus oscillates at the step rate."""

from __future__ import annotations

from dataclasses import dataclass

from orchestrator.tuning.pso import PsoError


@dataclass(frozen=True)
class Space:
    name: str
    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]

    @property
    def dimension(self) -> int:
        return len(self.names)

    def preset(self, position) -> dict[str, float]:
        if len(position) != self.dimension:
            raise PsoError(f"a {self.name} preset needs {self.dimension} values, got {len(position)}")
        return {n: float(v) for n, v in zip(self.names, position, strict=True)}


def _space(name, entries) -> Space:
    return Space(name, tuple(e[0] for e in entries), tuple(e[1] for e in entries), tuple(e[2] for e in entries))


WNN_PI = _space("wnn_pi", [("wnn_kp", 0.0, 60.0), ("wnn_ki", 0.0, 50.0)]
                + [(f"wnn_a_{k}", 0.1, 10.0) for k in range(1, 9)]
                + [(f"wnn_b_{k}", -5.0, 5.0) for k in range(1, 9)]
                + [(f"wnn_w_{k}", -10.0, 10.0) for k in range(1, 9)]
                + [("bat_ref_max_a", 40.0, 80.0), ("bat_ref_min_a", -20.0, -5.0)])
RWNN_PI = _space("rwnn_pi", [("rwnn_kp", 0.0, 60.0), ("rwnn_ki", 0.0, 50.0)]
                 + [(f"rwnn_{p}_{k}", lo, hi) for k in range(1, 5)
                    for p, lo, hi in (("a", 0.5, 25.0), ("b", -10.0, 10.0), ("w", -30.0, 30.0))])
PI = _space("pi", [("fc_kpv", 1.0, 40.0), ("fc_kiv", 0.1, 10.0), ("pi_kp", 1.0, 60.0), ("pi_ki", 0.1, 50.0)])
SPACES = {"wnn_pi": WNN_PI, "rwnn_pi": RWNN_PI, "pi": PI}


def space_for(battery_control: str) -> Space:
    try:
        return SPACES[battery_control]
    except KeyError:
        raise PsoError(f"no tuning space for '{battery_control}'; valid: {', '.join(SPACES)}") from None
