"""Urban training towns: ``suburb``, ``roundabout_town``, ``tjunctions`` and ``mixed``."""

from __future__ import annotations

from php_cli.world.builder import TownBuilder
from php_cli.world.lanes import URBAN_SPEED
from php_cli.world.town import Town
from php_cli.world.towns.kit import Layout

CITY = URBAN_SPEED  # [m/s]
ARTERIAL = 16.7  # [m/s]


def suburb() -> Town:
    """Four signalised 4-way junctions (two-way 1+1 roads, crosswalks), outer arms joined by U-loops."""
    b = TownBuilder("suburb", description=suburb.__doc__)
    lay = Layout(b)
    size, out = 220.0, 75.0
    for i in range(2):
        for k in range(2):
            lay.node(f"J{i}{k}", (i * size, k * size), "signalised", 12.0, crosswalks=True)
    road = {"lanes": 1, "back": 1, "speed": CITY, "radius": 25.0}
    lay.edge("J00", "J10", **road)
    lay.edge("J01", "J11", **road)
    lay.edge("J00", "J01", **road)
    lay.edge("J10", "J11", **road)
    lay.edge("J00", "J10", via=[(0.0, -out), (size, -out)], **road)
    lay.edge("J01", "J11", via=[(0.0, size + out), (size, size + out)], **road)
    lay.edge("J00", "J01", via=[(-out, 0.0), (-out, size)], **road)
    lay.edge("J10", "J11", via=[(size + out, 0.0), (size + out, size)], **road)
    lay.build()
    return b.build(route_length=(200.0, 600.0))


def roundabout_town() -> Town:
    """A 4-arm roundabout whose arms loop back in pairs; a 3-arm roundabout and a priority T on the loops."""
    b = TownBuilder("roundabout_town", description=roundabout_town.__doc__)
    lay = Layout(b)
    road = {"lanes": 1, "back": 1, "speed": ARTERIAL, "radius": 40.0}
    lay.node("O", (0.0, 0.0), "roundabout", 30.0, ring=18.0)
    lay.node("T", (130.0, 260.0), "priority", 10.0)
    lay.node("UT", (130.0, 420.0), "uturn")
    lay.node("R", (-260.0, -260.0), "roundabout", 26.0, ring=14.0)
    lay.node("UR", (-400.0, -400.0), "uturn")
    lay.edge("O", "T", via=[(0.0, 260.0)], **road)
    lay.edge("T", "O", via=[(260.0, 260.0), (260.0, 0.0)], **road)
    lay.edge("T", "UT", **road)
    lay.edge("O", "R", via=[(0.0, -260.0)], **road)
    lay.edge("R", "O", via=[(-260.0, 0.0)], **road)
    lay.edge("R", "UR", **road)
    lay.build()
    return b.build(route_length=(200.0, 600.0))


def tjunctions() -> Town:
    """A 2+2 main street with priority T-junctions both sides; 1+1 side roads, a back road, U-turn ends."""
    b = TownBuilder("tjunctions", description=tjunctions.__doc__)
    lay = Layout(b)
    main = {"lanes": 2, "back": 2, "speed": ARTERIAL}
    side = {"lanes": 1, "back": 1, "speed": CITY, "radius": 30.0}
    lay.node("UW", (-250.0, 0.0), "uturn")
    lay.node("UE", (1000.0, 0.0), "uturn")
    for name, x in (("T1", 200.0), ("T2", 400.0), ("T3", 600.0), ("T4", 800.0)):
        lay.node(name, (x, 0.0), "priority", 14.0, major=(0.0, 180.0))
    lay.node("B1", (400.0, 220.0), "priority", 10.0, major=(0.0, 180.0))
    lay.node("UB", (400.0, 380.0), "uturn")
    lay.node("B2", (400.0, -220.0), "priority", 10.0, major=(90.0, 0.0))
    lay.node("US", (250.0, -220.0), "uturn")
    lay.edge("UW", "T1", **main)
    lay.edge("T1", "T2", **main)
    lay.edge("T2", "T3", **main)
    lay.edge("T3", "T4", **main)
    lay.edge("T4", "UE", **main)
    lay.edge("T1", "B1", via=[(200.0, 220.0)], **side)
    lay.edge("B1", "T4", via=[(800.0, 220.0)], **side)
    lay.edge("B1", "UB", **side)
    lay.edge("T2", "B2", **side)
    lay.edge("B2", "T3", via=[(600.0, -220.0)], **side)
    lay.edge("B2", "US", **side)
    lay.build()
    return b.build(route_length=(200.0, 600.0))


def mixed() -> Town:
    """A 2+2 arterial from a signalised crossroads (crosswalks) to a roundabout; 1+1 loops with priority Ts."""
    b = TownBuilder("mixed", description=mixed.__doc__)
    lay = Layout(b)
    main = {"lanes": 2, "back": 2, "speed": ARTERIAL}
    side = {"lanes": 1, "back": 1, "speed": CITY, "radius": 35.0}
    lay.node("S", (0.0, 0.0), "signalised", 14.0, crosswalks=True)
    lay.node("R", (420.0, 0.0), "roundabout", 34.0, ring=20.0)
    lay.node("P1", (0.0, 300.0), "priority", 10.0, major=(270.0, 0.0))
    lay.node("P2", (0.0, -300.0), "priority", 10.0, major=(90.0, 0.0))
    lay.node("UW", (-260.0, 0.0), "uturn")
    lay.node("UE", (680.0, 0.0), "uturn")
    lay.node("U1", (-220.0, 300.0), "uturn")
    lay.node("U2", (-220.0, -300.0), "uturn")
    lay.edge("UW", "S", **main)
    lay.edge("S", "R", **main)
    lay.edge("R", "UE", **main)
    lay.edge("S", "P1", **side)
    lay.edge("S", "P2", **side)
    lay.edge("P1", "R", via=[(420.0, 300.0)], **side)
    lay.edge("P2", "R", via=[(420.0, -300.0)], **side)
    lay.edge("P1", "U1", **side)
    lay.edge("P2", "U2", **side)
    lay.build()
    return b.build(route_length=(200.0, 600.0))


def downtown() -> Town:
    """A 2x3 grid of signalised 4-way junctions (two-way 2+2 roads, crosswalks); outer arms looped or U-turned."""
    b = TownBuilder("downtown", description=downtown.__doc__)
    lay = Layout(b)
    dx, dy, out = 160.0, 140.0, 80.0  # junction spacing east and north, loop offset [m]
    road = {"lanes": 2, "back": 2, "speed": CITY, "radius": 30.0}
    for i in range(2):
        for k in range(3):
            lay.node(f"J{i}{k}", (i * dx, k * dy), "signalised", 14.0, crosswalks=True)
    lay.node("UW", (-out - 140.0, 2 * dy), "uturn")
    lay.node("UE", (dx + out + 140.0, 0.0), "uturn")
    for k in range(3):
        lay.edge(f"J0{k}", f"J1{k}", **road)
    for i in range(2):
        for k in range(2):
            lay.edge(f"J{i}{k}", f"J{i}{k + 1}", **road)
    top = 2 * dy
    lay.edge("J00", "J10", via=[(0.0, -out), (dx, -out)], **road)
    lay.edge("J02", "J12", via=[(0.0, top + out), (dx, top + out)], **road)
    lay.edge("J00", "J01", via=[(-out, 0.0), (-out, dy)], **road)
    lay.edge("J11", "J12", via=[(dx + out, dy), (dx + out, top)], **road)
    lay.edge("J02", "UW", **road)
    lay.edge("J10", "UE", **road)
    lay.build()
    return b.build(route_length=(200.0, 600.0))
