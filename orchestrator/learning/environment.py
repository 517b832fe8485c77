"""A Gymnasium environment over the co-simulation: an agent sets the fuel cell's power at every EMS
period while the real FMUs run the vehicle, through the same master as ``run``.

The case is the vehicle of :func:`orchestrator.case.prepare` with the EMS FMU's ``external``
strategy: the agent's action, a share of the EMS's largest FC power ``p_fc_max_w`` in [0, 1], sets
the EMS input ``p_fc_request_w``, the FC bus power asked for, under the EMS's SOC supervision and
limits like every other strategy's decision. One environment
step is one EMS period (the EMS instance's ``period_s``, 0.1 s): the master steps its base steps
of it (the C loop or the Python one, :meth:`orchestrator.masters.master.CoSimulation.stepper`).

Observation (float32, :data:`OBSERVATION`): what an EMS may see: the battery's SOC, the
ultracapacitor's voltage, the speed, the acceleration over the last period, the filtered load, the
load, the stack's power, whether the stack is on, and the FC reference the EMS gave last.

Reward per step: minus the hydrogen used in it (g), minus the wear it caused priced at
``wear_weight_g_per_usd`` (the stack's and the pack's life used times their replacement prices,
:mod:`orchestrator.results.economy`), minus ``soc_weight_g`` times the squared distance of the SOC
from its start, per second; at the episode's end, minus the hydrogen the charge lost since the
start would cost to put back (``soc_value_g_per_unit`` per unit of SOC; a gain is credited alike).

A step the co-simulation cannot complete (a signal beyond its physical range, an FMU's error: an
action can drive the vehicle there) ends the episode with the reward ``-failure_penalty_g`` and
the error in ``info["error"]``; the next step needs a reset.

Timing: the EMS FMU decides at the end of each of its steps, from the inputs of that step, and its
reference holds over the next period, for every strategy; so does the agent's action. The
reference over the first period is the one the EMS publishes when it leaves initialisation: the
request ``reset(options={"initial_action": a})`` (default 0).

Episodes drive one of ``cycles`` (chosen at random at each reset when several are given) for
``episode_s`` (default the cycle's length), from the cycle's start or, with ``random_start``,
from a time drawn in it (the cycle repeats past its end). ``reset(seed=...)`` draws both from the
environment's generator, so a seed gives the same episode.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

from orchestrator.case import Case, prepare
from orchestrator.masters.master import CoSimulation, MasterError
from orchestrator.results.recorder import Recorder

OBSERVATION = (
    ("battery_soc", "1", 0.0, 1.0),
    ("uc_voltage", "V", 0.0, 500.0),
    ("speed", "m/s", 0.0, 100.0),
    ("acceleration", "m/s^2", -50.0, 50.0),
    ("filtered_load_power", "W", -1e6, 1e6),
    ("load_power", "W", -1e6, 1e6),
    ("fc_power", "W", 0.0, 1e6),
    ("fc_on", "1", 0.0, 1.0),
    ("fc_power_ref", "W", 0.0, 1e6),
)
"""(name, unit, low, high) of each observation, in order."""
SIGNALS = (
    "battery_soc",
    "uc_voltage",
    "speed",
    "filtered_load_power",
    "load_power",
    "fc_power",
    "fc_power_ref",
    "h2_used",
)
"""The roles read at every step (the acceleration and the stack's state follow from them)."""
WEAR_SIGNALS = ("fc_life_used", "battery_life_used")
FC_ON_W = 1.0
"""The stack counts as on above this power (W)."""
POLICY_INPUTS = (0, 1, 4, 5, 8)
"""The observations the shipped ``learned`` strategy reads, in the order of
:data:`components.ems.learned.FEATURES` (SOC, bus voltage = the UC's, filtered load, load, last
FC reference): what the EMS FMU itself has at each decision."""


class FuelCellHybridEnv(gym.Env):
    """The vehicle's energy management as an episodic control task (module text)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        cycles: str | tuple[str, ...] = "udds",
        episode_s: float | None = None,
        random_start: bool = False,
        fmu_dir: str | Path | None = None,
        step_s: float | None = None,
        soc_weight_g: float = 0.0,
        soc_value_g_per_unit: float = 123.0,
        wear_weight_g_per_usd: float = 0.0,
        failure_penalty_g: float = 100.0,
        overrides: dict | None = None,
    ):
        from orchestrator.cycles import cycle_parameter
        from orchestrator.exchange.build import DEFAULT_OUT, ensure_built

        self.cycles = (cycles,) if isinstance(cycles, str) else tuple(cycles)
        if not self.cycles:
            raise ValueError("cycles: at least one drive cycle")
        self.durations = {c: cycle_parameter(c)[1].duration_s for c in self.cycles}
        if episode_s is not None and not (math.isfinite(episode_s) and 0 < episode_s):
            raise ValueError(f"episode_s = {episode_s!r}: a positive number of seconds")
        for name, value in (
            ("soc_weight_g", soc_weight_g),
            ("soc_value_g_per_unit", soc_value_g_per_unit),
            ("wear_weight_g_per_usd", wear_weight_g_per_usd),
            ("failure_penalty_g", failure_penalty_g),
        ):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} = {value!r}: a finite number, 0 or more")
        self.episode_s, self.random_start = episode_s, random_start
        self.soc_weight_g, self.soc_value_g_per_unit = soc_weight_g, soc_value_g_per_unit
        self.wear_weight_g_per_usd, self.failure_penalty_g = wear_weight_g_per_usd, failure_penalty_g
        self.overrides = dict(overrides or {})
        self.step_s = step_s
        if fmu_dir is None:
            ensure_built(DEFAULT_OUT)
            fmu_dir = DEFAULT_OUT
        self.fmu_dir = Path(fmu_dir)
        first = self._prepare(self.cycles[0], 0.0)
        ems = first.system.component_of("EMS")
        from components.ems.strategies import EmsParameters

        self.p_fc_max_w = float(ems.parameters.get("p_fc_max_w", EmsParameters.default().p_fc_max_w))
        self.period_s = ems.period_s or first.options.step_s
        self.action_space = gym.spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = gym.spaces.Box(
            np.array([low for *_, low, _ in OBSERVATION], dtype=np.float32),
            np.array([high for *_, high in OBSERVATION], dtype=np.float32),
            dtype=np.float32,
        )
        self.sim: CoSimulation | None = None

    # -- an episode ---------------------------------------------------------------------------
    def _prepare(self, cycle: str, start_s: float):
        overrides = {**self.overrides, "drive_cycle.after_end": "repeat", "drive_cycle.start_s": start_s}
        case = Case(cycle, "external", overrides=overrides, step_s=self.step_s, stop_time_s=self.episode_s)
        return prepare(case, self.fmu_dir)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.close()
        cycle = self.cycles[int(self.np_random.integers(len(self.cycles)))]
        duration = self.durations[cycle]
        start = float(self.np_random.uniform(0.0, duration)) if self.random_start else 0.0
        prepared = self._prepare(cycle, round(start, 1))
        initial = float((options or {}).get("initial_action", 0.0))
        if not 0.0 <= initial <= 1.0:
            raise ValueError(f"reset option initial_action = {initial!r}: a share of the largest FC power in [0, 1]")
        # the EMS's reference before the first step: what it publishes when it leaves initialisation
        prepared.system.component_of("EMS").parameters["p_fc_request_w"] = initial * self.p_fc_max_w
        roles, options_ = prepared.roles, prepared.options
        wear = [r for r in WEAR_SIGNALS if roles.has(r)]
        columns = [roles[r] for r in SIGNALS] + [roles[r] for r in wear]
        options_ = dataclasses.replace(options_, monitor=tuple(dict.fromkeys((*options_.monitor, *columns))))
        self.sim = CoSimulation(prepared.system, self.fmu_dir, options_)
        self.sim.initialize()
        h = options_.step_s
        self.h, self.per_action = h, max(1, round(self.period_s / h))
        self.n_steps = int(round((self.episode_s or duration) / h))
        sim = self.sim
        hot = [f"{s.name}.{v}" for s in sim.slots for v in s.hot_outputs]
        every = self.n_steps + 1  # no interval records: the environment reads the step records
        self.rec = Recorder(hot, hot, [], self.n_steps, every)
        self.stepper = sim.stepper(self.rec, every)
        self.columns = [hot.index(c) for c in columns]
        self.n_wear = len(wear)
        ems = sim._by_name[prepared.system.component_of("EMS").name]
        self.request = ems.fmu
        self.k = 0
        sim._record(self.rec, 0, 0.0)
        self.prices = self._wear_prices(prepared.system, wear)
        self.cycle, self.start_s = cycle, start
        values = self._read()
        self.soc_start, self.h2_before, self.wear_before = values[0], values[7], values[8:]
        self.speed_before = values[2]
        return self._observation(values, 0.0), {"cycle": cycle, "start_s": start, "time_s": 0.0}

    def _wear_prices(self, system, wear_roles) -> np.ndarray:
        """USD per unit of life used, in the order of the wear signals."""
        from orchestrator.results.economy import Prices
        from orchestrator.sources import sources_of

        prices, ratings = Prices.default(), sources_of(system).ratings
        usd = {
            "fc_life_used": prices.stack_usd_per_kw * ratings.get("stack_kw", 0.0),
            "battery_life_used": prices.pack_usd_per_kwh * ratings.get("pack_kwh", 0.0),
        }
        return np.array([usd[r] for r in wear_roles])

    def _read(self) -> np.ndarray:
        row = self.rec.real[self.rec.rows - 1]
        return row[self.columns]

    def _read_finite(self) -> np.ndarray:
        values = self._read()
        return np.where(np.isfinite(values), values, 0.0)

    def _observation(self, values: np.ndarray, acceleration: float) -> np.ndarray:
        soc, v_uc, speed, filtered, load, p_fc, p_ref = values[:7]
        on = 1.0 if p_fc > FC_ON_W else 0.0
        observation = np.array([soc, v_uc, speed, acceleration, filtered, load, p_fc, on, p_ref], dtype=np.float32)
        return np.clip(observation, self.observation_space.low, self.observation_space.high)

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("step before reset: call reset() first")
        share = np.asarray(action, dtype=np.float64).reshape(-1)
        if share.size != 1 or not np.isfinite(share[0]) or not 0.0 <= share[0] <= 1.0:
            raise ValueError(
                f"action {np.asarray(action).tolist()!r}: one share of the EMS's largest FC power "
                f"({self.p_fc_max_w:g} W) in the action space [0, 1]"
            )
        self.request.set_values({"p_fc_request_w": float(share[0]) * self.p_fc_max_w})
        k_end = min(self.n_steps, self.k + self.per_action)
        self.rec.reserve(k_end - self.k)
        first = self.rec.rows
        try:
            failed = self.stepper.run(self.k, k_end, self.h)
            if failed is not None:
                slot, call, status, t = failed
                self.sim._check(slot, status, call, t)
            self.sim.check_physical(self.rec, first)
        except MasterError as exc:  # the vehicle cannot go on: the episode ends, at a price
            observation = self._observation(self._read_finite(), 0.0)
            self.close()
            error = str(exc).splitlines()[0]
            return observation, -self.failure_penalty_g, True, False, {"time_s": self.k * self.h, "error": error}
        dt = (k_end - self.k) * self.h
        self.k = k_end
        values = self._read()
        soc, speed, h2 = values[0], values[2], values[7]
        wear = values[8:]
        h2_g = h2 - self.h2_before
        wear_usd = float(np.dot(wear - self.wear_before, self.prices)) if self.n_wear else 0.0
        reward = -h2_g - self.wear_weight_g_per_usd * wear_usd - self.soc_weight_g * (soc - self.soc_start) ** 2 * dt
        terminated = self.k >= self.n_steps
        if terminated:
            reward -= self.soc_value_g_per_unit * (self.soc_start - soc)
        acceleration = (speed - self.speed_before) / dt
        self.h2_before, self.wear_before, self.speed_before = h2, wear, speed
        info = {"time_s": self.k * self.h, "h2_g": float(h2_g), "wear_usd": wear_usd, "soc": float(soc)}
        return self._observation(values, acceleration), float(reward), terminated, False, info

    def close(self):
        if self.sim is not None:
            self.sim.free()
            self.sim = None
