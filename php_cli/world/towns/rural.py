"""Rural training towns: ``twoway_village``, ``figure8`` and ``countryside``.

Two-way 1+1 roads, unsignalised junctions where the major road has the right of way,
and dead ends that turn traffic round in a U-turn bulb.
"""

from __future__ import annotations

from php_cli.world.builder import TownBuilder
from php_cli.world.town import Town
from php_cli.world.towns.kit import Layout

VILLAGE = 16.7  # [m/s]
RURAL = 20.0  # [m/s]
OPEN_ROAD = 22.0  # [m/s]


def twoway_village() -> Town:
    """A village loop of 1+1 roads: priority crossroads and T-junctions, four U-turn dead ends."""
    b = TownBuilder("twoway_village", description=twoway_village.__doc__)
    lay = Layout(b)
    road = {"lanes": 1, "back": 1, "speed": VILLAGE, "radius": 40.0}
    lay.node("A", (0.0, 0.0), "priority", 10.0, major=(0.0, 180.0))
    lay.node("B", (400.0, 0.0), "priority", 10.0, major=(180.0, 90.0))
    lay.node("C", (400.0, 350.0), "priority", 10.0, major=(270.0, 180.0))
    lay.node("UW", (-220.0, 0.0), "uturn")
    lay.node("US", (0.0, -200.0), "uturn")
    lay.node("UB", (400.0, -180.0), "uturn")
    lay.node("UE", (750.0, 650.0), "uturn")
    lay.edge("A", "B", **road)
    lay.edge("B", "C", **road)
    lay.edge("A", "C", via=[(0.0, 350.0)], **road)
    lay.edge("A", "UW", **road)
    lay.edge("A", "US", **road)
    lay.edge("B", "UB", **road)
    lay.edge("C", "UE", via=[(600.0, 350.0), (750.0, 500.0)], **{**road, "speed": RURAL, "radius": 60.0})
    lay.build()
    return b.build(route_length=(200.0, 600.0))


def figure8() -> Town:
    """A winding 1+1 rural figure-eight that crosses itself at a priority crossroads; two spurs with U-turns."""
    b = TownBuilder("figure8", description=figure8.__doc__)
    lay = Layout(b)
    road = {"lanes": 1, "back": 1, "speed": RURAL, "radius": 80.0}
    lay.node("X", (0.0, 0.0), "priority", 12.0, major=(45.0, 225.0))
    lay.node("TE", (500.0, 0.0), "priority", 10.0, major=(90.0, 270.0))
    lay.node("TW", (-350.0, 200.0), "priority", 10.0, major=(0.0, 180.0))
    lay.node("UE", (720.0, 0.0), "uturn")
    lay.node("UW", (-350.0, 420.0), "uturn")
    lay.edge("X", "TE", via=[(200.0, 200.0), (500.0, 200.0)], **road)
    lay.edge("TE", "X", via=[(500.0, -200.0), (200.0, -200.0)], **road)
    lay.edge("X", "TW", via=[(-200.0, 200.0)], **road)
    lay.edge("TW", "X", via=[(-550.0, 200.0), (-550.0, -200.0), (-200.0, -200.0)], **road)
    lay.edge("TE", "UE", **road)
    lay.edge("TW", "UW", **road)
    lay.build()
    return b.build(route_length=(200.0, 600.0))


def countryside() -> Town:
    """A curvy 1+1 country loop (22 m/s) cut by a chord with priority T-junctions and a crossroads with spurs."""
    b = TownBuilder("countryside", description=countryside.__doc__)
    lay = Layout(b)
    road = {"lanes": 1, "back": 1, "speed": OPEN_ROAD, "radius": 100.0}
    lay.node("T1", (0.0, 300.0), "priority", 10.0, major=(90.0, 270.0))
    lay.node("T2", (900.0, 300.0), "priority", 10.0, major=(90.0, 270.0))
    lay.node("X", (450.0, 300.0), "priority", 10.0, major=(0.0, 180.0))
    lay.node("UN", (450.0, 480.0), "uturn")
    lay.node("US", (450.0, 120.0), "uturn")
    lay.edge("T1", "T2", via=[(0.0, 550.0), (300.0, 700.0), (600.0, 600.0), (900.0, 650.0)], **road)
    lay.edge("T2", "T1", via=[(900.0, 50.0), (650.0, -100.0), (250.0, -50.0), (0.0, 50.0)], **road)
    chord = {**road, "speed": VILLAGE}
    lay.edge("T1", "X", **chord)
    lay.edge("X", "T2", **chord)
    lay.edge("X", "UN", **chord)
    lay.edge("X", "US", **chord)
    lay.build()
    return b.build(route_length=(200.0, 600.0))
