"""The end-to-end baseline's targets: the expert's future positions, at fixed times, in the ego frame.

A raw frame holds the ego's pose (``scene.ego_pose``) and its time (``timestamp``); the
frames of an episode are the expert's drive at 2 Hz. The waypoints of frame ``i`` are where
the ego's centre is ``dt``, ``2 dt``, ... ``K dt`` later in the same episode (linear in time
between the recorded frames; at 2 Hz and ``dt`` = 0.5 s they are the next K frames' poses),
seen from frame ``i``'s pose (x forward, y left). A waypoint past the episode's last frame
is not known (the raw dataset's ``plan_path`` runs on past it, but in space, not in time) and
is marked invalid: the loss leaves it out. Nothing is stored: any labelled dataset gives
them, without labelling it again.
"""

from __future__ import annotations

import numpy as np

from php_cli.label.reader import LabelledDataset


def future_waypoints(
    episode: np.ndarray, timestamp: np.ndarray, pose: np.ndarray, count: int, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's next ``count`` positions, ``dt`` apart in time, in its own ego frame.

    :param episode: (N,) episode of each frame
    :param timestamp: (N,) time of each frame [s]
    :param pose: (N, 3) the ego's x, y [m] and heading [rad], world frame
    :param count: waypoints per frame
    :param dt: time between waypoints [s]
    :return: waypoints (N, count, 2) float32 [m] and valid (N, count) bool (inside the episode's recording)
    """
    n = len(episode)
    out = np.zeros((n, count, 2), np.float32)
    valid = np.zeros((n, count), bool)
    ahead = dt * np.arange(1, count + 1)
    for e in np.unique(episode):
        rows = np.flatnonzero(episode == e)
        rows = rows[np.argsort(timestamp[rows], kind="stable")]
        t, x, y, heading = timestamp[rows], pose[rows, 0], pose[rows, 1], pose[rows, 2]
        when = t[:, None] + ahead  # (m, count)
        dx, dy = np.interp(when, t, x) - x[:, None], np.interp(when, t, y) - y[:, None]
        c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
        out[rows] = np.stack([c * dx + s * dy, -s * dx + c * dy], -1)
        valid[rows] = when <= t[-1] + 1e-6
    return out, valid


def dataset_waypoints(ds: LabelledDataset, count: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`future_waypoints` of every frame of ``ds``, in its frame order."""
    track = ds.ego_track(np.arange(len(ds)))
    return future_waypoints(track["episode_index"], track["timestamp"], track["ego_pose"], count, dt)
