"""Does the occupancy label hold what a camera sees? Participants on a labelled lane that mark none of its points.

    python benchmarks/occupancy_label.py runs/abval_raw                      # every episode
    python benchmarks/occupancy_label.py runs/ab_raw --episodes 40 --modes section,strip

Labels the raw dataset's episodes in memory once per ``LabelConfig.occupancy`` mode (the
label library, nothing written) and counts, per participant kind, the participants whose
box centre lies inside a labelled lane's polygon (its left edge and its right edge
reversed) and how many of them leave every point of every such lane free (occ = 1): a car
or walker the label does not see. Also prints the share of valid points that are occupied
and the labelling time per mode (one process). A final JSON line has the same figures.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np
import shapely

from php_cli.label.config import OCCUPANCY_MODES, LabelConfig
from php_cli.label.dataset import open_raw, read_episode
from php_cli.label.double_edge import label_frames
from php_cli.world import geometry as geo
from php_cli.world.scene import AGENT_OBSTACLE, AGENT_PEDESTRIAN, AGENT_VEHICLE

KINDS = {AGENT_VEHICLE: "vehicle", AGENT_PEDESTRIAN: "pedestrian", AGENT_OBSTACLE: "obstacle"}


def unseen_participants(sf, kinds: np.ndarray, labels: dict[str, np.ndarray]) -> dict[str, list[int]]:
    """Per kind name: [participants inside a labelled lane, of them marking no point of those lanes]."""
    out = {name: [0, 0] for name in KINDS.values()}
    nh = labels["points"].shape[2] // 2
    for f in range(len(sf)):
        valid = np.flatnonzero(labels["valid"][f])
        if not len(valid):
            continue
        pts = labels["points"][f, valid].astype(float)
        polygons = shapely.polygons(np.concatenate([pts[:, :nh], pts[:, nh:][:, ::-1], pts[:, :1]], axis=1))
        occupied = (labels["occ"][f, valid] == 0).any(axis=1)
        a, b = int(sf.agent_offsets[f]), int(sf.agent_offsets[f + 1])
        local = geo.to_frame(sf.agent_xy[a:b], sf.ego_pose[f])
        inside = shapely.contains_xy(polygons[None, :], local[:, :1], local[:, 1:])  # (agents, lanes)
        for k, row in zip(kinds[a:b].tolist(), inside, strict=True):
            if row.any() and k in KINDS:
                out[KINDS[k]][0] += 1
                out[KINDS[k]][1] += int(not occupied[row].any())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("raw", help="a raw dataset (php gen-data)")
    parser.add_argument("--episodes", type=int, default=0, help="the first N episodes (0: all)")
    parser.add_argument("--modes", default=",".join(OCCUPANCY_MODES), help="LabelConfig.occupancy modes to compare")
    args = parser.parse_args()
    raw = open_raw(args.raw)
    indexes = raw.episode_indexes()
    indexes = indexes[: args.episodes] if args.episodes > 0 else indexes
    episodes = [(read_episode(raw, i), raw.episode(i, columns=["scene.agents.kind"])) for i in indexes]
    episodes = [(sf, np.concatenate(t.column(0).to_pylist() or [[]]).astype(np.int64)) for sf, t in episodes]
    report = {"raw": args.raw, "episodes": len(indexes), "frames": sum(len(sf) for sf, _ in episodes), "modes": {}}
    print(f"{args.raw}: {len(indexes)} episodes, {report['frames']} frames")
    for mode in args.modes.split(","):
        cfg = replace(LabelConfig(), occupancy=mode)
        cfg.check()
        counts = {name: [0, 0] for name in KINDS.values()}
        points = occupied = 0
        seconds = 0.0
        for sf, kinds in episodes:
            t0 = time.perf_counter()
            labels = label_frames(sf, cfg)
            seconds += time.perf_counter() - t0
            for name, (n, unseen) in unseen_participants(sf, kinds, labels).items():
                counts[name][0] += n
                counts[name][1] += unseen
            valid = labels["valid"]
            points += int(valid.sum()) * labels["occ"].shape[-1]
            occupied += int((labels["occ"][valid] == 0).sum())
        row = {
            "label_ms_per_frame": 1000 * seconds / max(report["frames"], 1),
            "occupied_fraction": occupied / max(points, 1),
            **{name: {"on_a_lane": n, "marking_no_point": u} for name, (n, u) in counts.items()},
        }
        report["modes"][mode] = row
        parts = ", ".join(
            f"{name} {u} of {n} mark no point ({100 * u / n:.1f} %)" if n else f"{name} none on a lane"
            for name, (n, u) in counts.items()
        )
        print(f"  {mode:<8} {parts}; occupied points {100 * row['occupied_fraction']:.2f} %, "
              f"labelling {row['label_ms_per_frame']:.2f} ms/frame")  # fmt: skip
    print(json.dumps(report))


if __name__ == "__main__":
    main()
