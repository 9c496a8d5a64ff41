"""The renderer's configuration (kept apart so the ground and box modules share it)."""

from __future__ import annotations

from dataclasses import asdict, dataclass


@dataclass(frozen=True)
class RenderConfig:
    max_distance: float = 90.0  # boxes and lights farther than this from the ego are culled [m]
    ground_range: float = 80.0  # the coarse ground texture reaches this far around the ego, fog is total there [m]
    ground_resolution: float = 0.32  # its resolution [m/px]
    ground_cell: float = 16.0  # the coarse texture is anchored to cells this big and reused within one [m]
    near_range: float = 13.0  # half-size of the fine ground texture used for the nearest rows [m]
    near_resolution: float = 0.065  # [m/px]
    shadow_distance: float = 25.0  # agents within this of the ego cast shadows (on the fine texture only) [m]
    haze_start: float = 0.45  # distance haze starts at this fraction of ground_range, total at ground_range
    near: float = 0.05  # near clipping plane [m]
    dash_length: float = 3.0  # STRIPED markings: painted length [m]
    dash_gap: float = 6.0  # and the gap between dashes [m]
    marking_width: float = 0.15  # [m]
    sidewalk_width: float = 2.0  # pavement drawn around non-junction lanes [m]
    crosswalk_stripe: float = 0.5  # zebra bar width, and the gap between bars [m]
    stop_line_width: float = 0.4  # [m]
    antialias: bool = True  # anti-aliased box and marking edges

    def to_dict(self) -> dict:
        return asdict(self)
