"""``php towns``: list the towns with their size, junctions and longest route; draw them."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from php_cli.cli.common import BadInput, emit, output_option

COLUMNS = [  # (JSON key, table header)
    ("name", "name"),
    ("split", "split"),
    ("lanes", "lanes"),
    ("lane_km", "lane_km"),
    ("junctions", "junctions"),
    ("signalised_junctions", "signalised"),
    ("roundabouts", "roundabouts"),
    ("two_way_roads", "two_way_roads"),
    ("max_route_km", "max_route_km"),
]


def format_table(rows: list[dict]) -> str:
    """Rows as an aligned text table: text columns left-aligned, numbers right-aligned."""
    cells = [[h for _, h in COLUMNS]] + [[str(r[k]) for k, _ in COLUMNS] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(COLUMNS))]
    numeric = [not isinstance(rows[0][k], str) if rows else False for k, _ in COLUMNS]
    lines = []
    for c in cells:
        parts = [v.rjust(w) if num else v.ljust(w) for v, w, num in zip(c, widths, numeric, strict=True)]
        lines.append("  ".join(parts).rstrip())
    return "\n".join(lines)


def seed_of(value: str) -> int:
    """A ``--procedural`` value: a whole number >= 0 (BadInput otherwise)."""
    if not value.isdigit():
        raise BadInput(f"--procedural: a town seed is a whole number >= 0, not {value!r}")
    return int(value)


@click.command("towns")
@click.argument("names", nargs=-1)
@click.option("--procedural", "seeds", multiple=True, metavar="SEED",
              help="The generated town of SEED (proc-SEED); repeat for more.")  # fmt: skip
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list, one object per town, instead of a table.")
@output_option("--png", required=False, what="folder each town's top-down overview is drawn to (DIR/town_<name>.png)")
def towns(names: tuple[str, ...], seeds: tuple[str, ...], as_json: bool, output: str | None) -> None:
    """List the towns (all of them, or NAMES): split, lanes, lane km, junctions, longest route.

    max_route_km is the longest shortest route between two lanes of the town. With -o the
    PNG paths go to stdout, one a line (with --json: each town's "png"), and the table to stderr.
    A generated town is named proc-SEED (NAMES may hold such names, --procedural SEED is the same);
    the listing of all towns holds the hand-made ones.

    \b
    Example:
      php towns
      php towns --json | jq -r '.[] | select(.split == "eval") | .name'
      php towns city suburb -o /tmp/towns
      php towns --procedural 7 -o /tmp/towns
    """
    from php_cli.world.towns import TOWN_NAMES, get_town, is_town, summary, unknown_town

    unknown = [n for n in names if not is_town(n)]
    if unknown:
        raise BadInput(unknown_town(unknown[0]))
    chosen = [*names, *(f"proc-{seed_of(s)}" for s in seeds)]
    rows, written = [], []
    for name in chosen or TOWN_NAMES:
        town = get_town(name)
        facts = summary(town)
        rows.append({k: facts[k] for k, _ in COLUMNS})
        if output is not None:
            from php_cli.world.towns.plot import save_png

            written.append(str(save_png(town, Path(output) / f"town_{name}.png")))
            rows[-1]["png"] = written[-1]
    if as_json:
        emit(rows)
    elif output is not None:  # the paths are the result; the table is for the reader
        sys.stderr.write(format_table(rows) + "\n")
        sys.stdout.write("".join(f"{path}\n" for path in written))
    else:
        sys.stdout.write(format_table(rows) + "\n")
