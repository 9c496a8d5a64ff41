"""``php view``: draw one frame of a dataset (its cameras and a top-down scene) to a PNG."""

from __future__ import annotations

import warnings
from pathlib import Path

import click

from php_cli.cli.common import BadInput
from php_cli.dataset.format import DatasetError


def _echo_warnings(caught: list[warnings.WarningMessage]) -> None:
    for w in caught:
        click.echo(f"Warning: {w.message}", err=True)


def _ranges(indexes: list[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``"0..2, 5"``."""
    parts, start = [], None
    for i, v in enumerate(indexes):
        if start is None:
            start = v
        if i + 1 == len(indexes) or indexes[i + 1] != v + 1:
            parts.append(str(start) if start == v else f"{start}..{v}")
            start = None
    return ", ".join(parts) or "none"


@click.command(name="view")
@click.argument("dataset", type=click.Path(path_type=str))
@click.option("--episode", type=int, default=0, show_default=True, help="Episode index.")
@click.option("--frame", type=int, default=0, show_default=True, help="Frame index within the episode.")
@click.option("-o", "--output", required=True, type=click.Path(path_type=str), help="Output PNG file.")
@click.option("--topdown-size", type=int, default=448, show_default=True, help="Side of the top-down panel [px].")
@click.option("--metres", type=float, default=80.0, show_default=True, help="Ground the top-down panel spans [m].")
def view(dataset: str, episode: int, frame: int, output: str, topdown_size: int, metres: float) -> None:
    """Draw frame FRAME of episode EPISODE of DATASET to a PNG; prints its path.

    For a raw dataset: the four camera images, and below them the scene from above
    (lanes with their edges, junction lanes tinted, agents and the ego as boxes, lights
    in their lamp's colour, the plan path in yellow, the target point in red).

    \b
    Example:
      php view raw --episode 3 --frame 10 -o frame.png
    """
    from php_cli.dataset.reader import Dataset
    from php_cli.export.frame_view import ViewOptions, render_frame

    if topdown_size < 16 or metres <= 0:
        raise BadInput(f"--topdown-size must be at least 16 and --metres positive, not {topdown_size}, {metres}")
    out = Path(output)
    if out.is_dir():
        raise BadInput(f"{out}: is a folder; name a PNG file")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ds = Dataset(dataset)
        if episode not in ds.episode_indexes():
            raise BadInput(f"{dataset}: no episode {episode} (episodes: {_ranges(ds.episode_indexes())})")
        frames = ds.episode_meta(episode)["frames"]
        if not 0 <= frame < frames:
            raise BadInput(f"{dataset}: episode {episode} has {frames} frames (0..{frames - 1}), not frame {frame}")
        if ds.kind == "labelled":  # cameras with the planned lane, and the double-edge BEV panels
            from php_cli.label.view import render_labelled_frame

            image = render_labelled_frame(dataset, episode, frame)
        else:
            image = render_frame(ds, episode, frame, ViewOptions(topdown_size, metres))
    except DatasetError as e:
        raise BadInput(str(e)) from e
    except KeyError as e:
        raise BadInput(f"{dataset}: {e.args[0]}") from e
    except ValueError as e:
        raise BadInput(f"{dataset}: episode {episode} frame {frame}: {e}") from e
    finally:
        _echo_warnings(caught)
    import cv2

    ok, buf = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise click.ClickException(f"{out}: cannot encode the PNG")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(buf.tobytes())
    click.echo(str(out))
