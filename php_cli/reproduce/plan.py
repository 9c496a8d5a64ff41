"""What ``examples/reproduce.sh`` runs: the sizes, the trained variants, the driven rows, the suites.

The paper's claim is a comparison (Tables II-IV): the same data and budget for every
trained network, each driven on the same suites. This module is that comparison written
down once; :mod:`php_cli.reproduce.steps` turns it into ``php`` commands and
:mod:`php_cli.reproduce.report` reads their outputs back.

Rows of Table IV (the paper's ablation, Section IV-C): A has neither target-guided
planning (TGP, Eq. 7-8) nor hierarchical feature early fusion (HEF, Eq. 4-6) nor the
interpreter's double-edge late fusion (DLF, Eq. 10); B adds TGP, C adds HEF, D adds DLF.
C and D drive the same trained network: DLF is the interpreter's. ``e2e`` is the
end-to-end baseline of Figure 1(a) on the same backbone, images and data.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

# Every suite a row is driven on: Table IV's Carla Town01, Town05 Short and Long, 42 Routes.
SUITES = ("town01", "short", "long", "routes42")

# The training towns and their shares, as the issue-18 recipe made them (docs/model.md).
RECIPE_TOWNS = ("suburb", "suburb", "suburb", "mixed", "mixed", "tjunctions", "tjunctions", "twoway_village",
                "roundabout_town", "figure8", "countryside", "highway", "motorway", "suburb", "downtown",
                "downtown")  # fmt: skip
# The network recipe every PHP variant shares (docs/model.md, arm D of the issue-18 A/B).
RECIPE_SETTINGS = ("model.loss.signal=0.5", "model.position=sine+ray")


@dataclass(frozen=True)
class Size:
    """How much of everything: data, training budget, routes."""

    name: str
    towns: tuple[str, ...] = RECIPE_TOWNS
    episodes: int = 400  # training episodes (frames each: ``frames``)
    frames: int = 40
    image_size: int = 224  # camera renders [px], square (the network resizes to its preset's input)
    val_episodes: int = 30  # held-out city episodes for validation and the open-loop table
    data_seed: int = 51
    val_seed: int = 12
    preset: str = "small"
    steps: int = 4000
    batch_size: int = 16
    epoch_size: int = 2400  # frames between two validations
    val_frames: int = 600  # validation frames during training (0: all)
    lr: float = 7e-4
    warmup_steps: int = 200
    seeds: tuple[int, ...] = (1, 2)  # D and e2e are trained once per seed; A and B with the first
    routes: int = 0  # routes of each suite (0: all of them)
    timeout_per_m: float = 0.8  # the leaderboard's timeout [s per m of route]
    workers: int = 2  # gen-data and eval worker processes, train threads
    open_loop_frames: int = 0  # frames of the open-loop table (0: the whole validation set)
    stills: bool = True  # record the route where D and e2e differ most, for the figure of stills
    in_process: bool = False  # run the commands in this process (quick: no interpreter start per step)


FULL = Size("full")
QUICK = Size(
    "quick", towns=("suburb", "tjunctions"), episodes=2, frames=4, image_size=64, val_episodes=1, preset="tiny",
    steps=2, seeds=(1,),
    batch_size=2, epoch_size=4, val_frames=0, warmup_steps=1, routes=1, timeout_per_m=0.001, workers=1,
    stills=False, in_process=True,
)  # fmt: skip
SIZES = {s.name: s for s in (FULL, QUICK)}


@dataclass(frozen=True)
class Variant:
    """One trained network: ``php`` with its TGP / HEF switches, or ``e2e``."""

    name: str
    kind: str  # php | e2e
    seed: int
    tgp: bool = True
    hef: bool = True


@dataclass(frozen=True)
class Row:
    """One driven agent: a table row (``name``) for one seed (``variant``'s)."""

    name: str  # A | B | C | D | e2e | privileged | autopilot
    agent: str  # php eval --agent
    variant: str | None = None  # the trained network it drives
    dlf: bool = True

    @property
    def key(self) -> str:
        """The row's folder name: ``D-s1``, ``privileged``."""
        return self.name if self.variant is None else f"{self.name}-s{self.variant.rsplit('-s', 1)[1]}"


@dataclass(frozen=True)
class Plan:
    size: Size
    variants: tuple[Variant, ...] = field(default=())
    rows: tuple[Row, ...] = field(default=())
    suites: tuple[str, ...] = SUITES

    def to_dict(self) -> dict:
        return asdict(self)


def make_plan(size: Size) -> Plan:
    """The variants and rows of the comparison at ``size``."""
    first = size.seeds[0]
    variants = [Variant(f"A-s{first}", "php", first, tgp=False, hef=False),
                Variant(f"B-s{first}", "php", first, tgp=True, hef=False)]  # fmt: skip
    variants += [Variant(f"D-s{s}", "php", s) for s in size.seeds]
    variants += [Variant(f"e2e-s{s}", "e2e", s) for s in size.seeds]
    rows = [Row("A", "php", f"A-s{first}", dlf=False), Row("B", "php", f"B-s{first}", dlf=False)]
    for s in size.seeds:
        rows += [Row("C", "php", f"D-s{s}", dlf=False), Row("D", "php", f"D-s{s}", dlf=True)]
    rows += [Row("e2e", "e2e", f"e2e-s{s}") for s in size.seeds]
    rows += [Row("privileged", "privileged"), Row("autopilot", "autopilot")]
    return Plan(size, tuple(variants), tuple(rows))


ROW_ORDER = ("A", "B", "C", "D", "e2e", "privileged", "autopilot")
