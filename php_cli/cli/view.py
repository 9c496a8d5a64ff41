"""``php view``: draw one frame of a dataset (its cameras and a top-down scene) to a PNG."""

from __future__ import annotations

from pathlib import Path

import click
from click.core import ParameterSource

from php_cli.cli.common import BadInput, dataset_from, echo_warnings, output_option
from php_cli.dataset.format import DatasetError


@click.command(name="view")
@click.argument("dataset", type=click.Path(path_type=str))
@click.option("--episode", type=int, default=0, show_default=True, help="Episode index.")
@click.option("--frame", type=int, default=0, show_default=True, help="Frame index within the episode.")
@output_option(what="PNG file")
@click.option("--topdown-size", type=int, default=None,
              help="Side of the top-down panel [px]  [default: 448; 300 per BEV panel of a labelled dataset]")  # fmt: skip
@click.option("--metres", type=float, default=80.0, show_default=True,
              help="Ground the top-down panel spans [m] (raw datasets; a labelled one shows its bev_range).")  # fmt: skip
@click.pass_context
def view(
    ctx: click.Context, dataset: str, episode: int, frame: int, output: str, topdown_size: int | None, metres: float
) -> None:
    """Draw frame FRAME of episode EPISODE of DATASET (``-``: read it from stdin) to a PNG; prints its path.

    For a raw dataset: the four camera images, and below them the scene from above
    (lanes with their edges, junction lanes tinted, agents and the ego as boxes, lights
    in their lamp's colour, the plan path in yellow, the target point in red). For a
    labelled dataset: the cameras with the planned lane, and one BEV panel per label
    attribute over the dataset's bev_range. The shard holding the frame is validated
    first, as php info validates every shard.

    \b
    Example:
      php view raw --episode 3 --frame 10 -o frame.png
      php view labelled --episode 3 --frame 10 --topdown-size 400 -o labels.png
      php gen-data -o raw | php view - -o frame.png
    """
    dataset = dataset_from(dataset)
    from php_cli.dataset.reader import Dataset, validate
    from php_cli.export.frame_view import ViewOptions, render_frame

    if (topdown_size is not None and topdown_size < 16) or metres <= 0:
        raise BadInput(f"--topdown-size must be at least 16 and --metres positive, not {topdown_size}, {metres}")
    out = Path(output)
    if out.is_dir():
        raise BadInput(f"{out}: is a folder; name a PNG file")
    try:
        with echo_warnings():
            ds = Dataset(dataset)
            if episode not in ds.episode_indexes():
                from php_cli.export.source import ranges

                raise BadInput(f"{dataset}: no episode {episode} (episodes: {ranges(ds.episode_indexes())})")
            frames = ds.episode_meta(episode)["frames"]
            if not 0 <= frame < frames:
                raise BadInput(f"{dataset}: episode {episode} has {frames} frames (0..{frames - 1}), not frame {frame}")
            validate(dataset, decode=False, shards=[ds.episode_meta(episode)["shard"]])
            if ds.kind == "labelled":  # cameras with the planned lane, and the double-edge BEV panels
                from php_cli.label.view import render_labelled_frame

                if ctx.get_parameter_source("metres") == ParameterSource.COMMANDLINE:
                    raise BadInput(
                        f"--metres: {dataset} is a labelled dataset; its BEV panels span its bev_range "
                        f"{ds.info['config'].get('bev_range')} [m] (--metres applies to raw datasets)"
                    )
                panel = {} if topdown_size is None else {"panel": topdown_size}
                image = render_labelled_frame(dataset, episode, frame, **panel)
            else:
                image = render_frame(ds, episode, frame, ViewOptions(topdown_size or 448, metres))
    except DatasetError as e:
        raise BadInput(str(e)) from e
    except KeyError as e:
        raise BadInput(f"{dataset}: {e.args[0]}") from e
    except ValueError as e:
        raise BadInput(f"{dataset}: episode {episode} frame {frame}: {e}") from e
    import cv2

    ok, buf = cv2.imencode(".png", cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    if not ok:
        raise click.ClickException(f"{out}: cannot encode the PNG")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(buf.tobytes())
    click.echo(str(out))
