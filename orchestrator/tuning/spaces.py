"""The parameter spaces the tuner searches (SYSTEM.md 6): names of Converters FMU parameters and
their bounds, alike for the three battery controllers so that a comparison of the tuned ones is
fair. The upper bound of the proportional gains respects the sampled ESR bound of the voltage loops
(docs/control.md): beyond about 80 A/V the bus oscillates at the step rate."""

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


def _gains(prefix: str) -> list[tuple[str, float, float]]:
    """Kp up to the stability bound of the sampled bus loop, Ki to 50 A/(V s): the same for all three."""
    return [(f"{prefix}_kp", 0.0, 60.0), (f"{prefix}_ki", 0.0, 50.0)]


SATURATION = [("bat_ref_max_a", 40.0, 80.0), ("bat_ref_min_a", -20.0, -5.0)]
"""The battery controller's output limits, searched within the battery's rated current
(Table IV-11: 80 A discharge, 20 A charge)."""


def _wavelons(prefix: str, n: int) -> list[tuple[str, float, float]]:
    """Dilation (V of bus error), translation (V) and weight (A) of each wavelon: the same bounds
    for the feed-forward and the recurrent network."""
    return [
        (f"{prefix}_{p}_{k}", lo, hi)
        for p, lo, hi in (("a", 0.2, 20.0), ("b", -10.0, 10.0), ("w", -40.0, 40.0))
        for k in range(1, n + 1)
    ]


PI = _space("pi", _gains("pi") + SATURATION)
WNN_PI = _space("wnn_pi", _gains("wnn") + _wavelons("wnn", 8) + SATURATION)
RWNN_PI = _space(
    "rwnn_pi", _gains("rwnn") + _wavelons("rwnn", 4) + [("rwnn_phi", -1.0, 1.0), ("rwnn_r", -0.2, 0.2)] + SATURATION
)
SPACES = {"pi": PI, "wnn_pi": WNN_PI, "rwnn_pi": RWNN_PI}
"""Every parameter of each battery controller: its PI gains, its output saturation and, for the
networks, every wavelon's dilation, translation and weight and the RWNN's self- and output
feedback (eq. 3.13, 3.15)."""


def space_for(battery_control: str) -> Space:
    try:
        return SPACES[battery_control]
    except KeyError:
        raise PsoError(f"no tuning space for '{battery_control}'; valid: {', '.join(SPACES)}") from None
