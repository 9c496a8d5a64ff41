"""``city``, the held-out evaluation town (the paper's Town05 role).

A 3x3 grid of signalised 4-way junctions, 180 m apart, joined by two-way roads with
two lanes each way at the urban limit (50 km/h), crosswalks on every arm. A roundabout sits off the
middle of the west and the east side, each tied to the grid's corners by L-shaped
roads; U-loops and U-turn bulbs close the remaining outer arms, so traffic circulates
forever and routes of 1-2 km fit.
"""

from __future__ import annotations

from php_cli.world.builder import TownBuilder
from php_cli.world.lanes import URBAN_SPEED
from php_cli.world.town import Town
from php_cli.world.towns.kit import Layout

BLOCK = 180.0  # junction spacing [m]
SPEED = URBAN_SPEED  # [m/s]
SETBACK = 15.0  # stop line from the junction centre [m]
RING = 22.0  # roundabout ring radius [m]


def build() -> Town:
    b = TownBuilder("city", split="eval", description=__doc__.strip().splitlines()[0].strip("`"))
    lay = Layout(b)
    road = {"lanes": 2, "back": 2, "speed": SPEED}
    for i in range(3):
        for k in range(3):
            lay.node(f"J{i}{k}", (i * BLOCK, k * BLOCK), "signalised", SETBACK, crosswalks=True)
    mid, top = BLOCK, 2 * BLOCK
    west, east = -170.0, 2 * BLOCK + 170.0
    lay.node("RW", (west, mid), "roundabout", RING + 14.0, ring=RING)
    lay.node("RE", (east, mid), "roundabout", RING + 14.0, ring=RING)
    lay.node("UW", (west - 220.0, mid), "uturn")
    lay.node("UE", (east + 220.0, mid), "uturn")
    lay.node("US", (top, -160.0), "uturn")
    lay.node("UN", (top, top + 160.0), "uturn")
    for i in range(3):
        for k in range(3):
            if i < 2:
                lay.edge(f"J{i}{k}", f"J{i + 1}{k}", **road)
            if k < 2:
                lay.edge(f"J{i}{k}", f"J{i}{k + 1}", **road)
    # Outer arms: the west and east middles go to the roundabouts, corners are tied to them.
    lay.edge("J01", "RW", **road)
    lay.edge("RW", "J02", via=[(west, top)], radius=30.0, **road)
    lay.edge("RW", "J00", via=[(west, 0.0)], radius=30.0, **road)
    lay.edge("RW", "UW", **road)
    lay.edge("J21", "RE", **road)
    lay.edge("RE", "J22", via=[(east, top)], radius=30.0, **road)
    lay.edge("RE", "J20", via=[(east, 0.0)], radius=30.0, **road)
    lay.edge("RE", "UE", **road)
    lay.edge("J00", "J10", via=[(0.0, -90.0), (BLOCK, -90.0)], radius=30.0, **road)
    lay.edge("J02", "J12", via=[(0.0, top + 90.0), (BLOCK, top + 90.0)], radius=30.0, **road)
    lay.edge("J20", "US", **road)
    lay.edge("J22", "UN", **road)
    lay.build()
    return b.build(route_length=(300.0, 900.0))
