"""The town: lanes, junctions, signals and crosswalks of one map, built once and shared.

A :class:`Town` is static: nothing in it changes while an episode runs (light states
live in :mod:`php_cli.world.lights`, vehicles in :mod:`php_cli.world.traffic`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from php_cli.world.lanes import LaneRecord
from php_cli.world.network import TownNetwork


@dataclass
class Junction:
    """A place where lanes cross or merge.

    ``kind``: ``"signalised"``, ``"priority"`` (unsignalised, major road has way),
    ``"roundabout"`` or ``"merge"`` (ramps).
    """

    id: int
    kind: str
    centre: np.ndarray  # (2,) [m]
    radius: float  # extent of the junction area [m]
    connectors: list[int] = field(default_factory=list)  # lane ids inside the junction
    approaches: list[int] = field(default_factory=list)  # lane ids whose end enters it


@dataclass
class SignalHead:
    """One traffic light: the stop line at the end of ``lanes`` (all ending there)."""

    id: int
    junction: int
    lanes: list[int]  # approach lanes governed by this head
    position: np.ndarray  # (2,) centre of the stop line [m]
    heading: float  # driving direction of the approach [rad]
    width: float  # length of the stop line across the approach [m]
    group: int  # phase group within its junction's plan


@dataclass
class SignalPlan:
    """Fixed-time plan of a signalised junction: groups get green one after another.

    Groups never conflict with each other's movements by construction (each approach
    its own group or non-conflicting pairs), so a green light means a free junction.
    """

    junction: int
    groups: int  # number of phase groups
    green: float = 12.0  # [s]
    yellow: float = 3.0  # [s]
    all_red: float = 2.0  # [s]
    offset: float = 0.0  # [s] phase shift of the cycle

    @property
    def cycle(self) -> float:
        return self.groups * (self.green + self.yellow + self.all_red)


@dataclass
class Crosswalk:
    """A zebra crossing over ``lanes`` near a junction; walkers go while its group is red."""

    id: int
    junction: int
    start: np.ndarray  # (2,) kerb point where walkers start [m]
    end: np.ndarray  # (2,) opposite kerb [m]
    width: float  # [m]
    lanes: list[int]  # lanes it crosses
    group: int | None  # signal group whose red lets pedestrians walk (None: unsignalised)


@dataclass
class Town:
    name: str
    split: str  # "train" or "eval"
    network: TownNetwork
    junctions: list[Junction]
    signal_heads: list[SignalHead]
    signal_plans: dict[int, SignalPlan]
    crosswalks: list[Crosswalk]
    route_length: tuple[float, float]  # default random route length range [m]
    description: str = ""
    two_way_roads: int = 0
    traffic_density: float = 1.0 / 45.0  # NPC vehicles per lane metre near the ego

    @property
    def lanes(self) -> list[LaneRecord]:
        return self.network.records

    def lane(self, lane_id: int) -> LaneRecord:
        return self.network.records[lane_id]
