"""The preview computer (paper, sections 2 and 4): one pose + the path -> PreviewState content.

Per odometry sample: project the pose onto the reference path near the last match (the hint),
infer the preview time T_p with the fuzzy controller from |lateral deviation| and the largest
|curvature| a short window ahead, set ``L_eff = max(T_p * V_ref, min_preview_distance_m)`` with
V_ref the planned speed at the vehicle's projection, and express the path point L_eff ahead in
the vehicle frame: its lateral coordinate is the paper's preview deviation y_L2.

No rclpy here; :mod:`fdwev_control.preview_node` converts messages and calls
:meth:`PreviewComputer.compute`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fdwev_common.param_schema import check_config, tunable
from fdwev_common.path_geometry import DEFAULT_SEARCH_AHEAD_M, DEFAULT_SEARCH_BACK_M, ReferencePath
from fdwev_control.fuzzy_preview import FuzzyPreview, FuzzyPreviewConfig
from fdwev_control.tracking import PreviewInfo


@dataclass(frozen=True)
class PreviewConfig:
    """How the preview distance and the fuzzy inputs are formed (the fuzzy sets themselves are
    in :class:`fdwev_control.fuzzy_preview.FuzzyPreviewConfig`)."""

    # At low speed T_p * V_ref would collapse towards 0 and the CC law kappa = 2 y_L2 / L_eff^2
    # would explode; 3 m is about 1.1 wheelbases.
    min_preview_distance_m: float = tunable(
        3.0, "floor of the preview distance L_eff = T_p * V_ref", "m", min=0.5, max=100.0
    )
    # So T_p shortens before a bend enters the preview distance (2 s is about the longest T_p).
    curvature_lookahead_time_s: float = tunable(
        2.0, "fuzzy input 'curvature ahead' = max |curvature| over this time at V_ref ahead", "s",
        min=0.0, max=10.0,
    )
    min_curvature_lookahead_m: float = tunable(
        5.0, "minimum length of the curvature-ahead window", "m", min=0.0, max=200.0
    )
    search_back_m: float = tunable(
        DEFAULT_SEARCH_BACK_M, "projection: how far behind the last match to search", "m", min=0.1, max=100.0
    )
    search_ahead_m: float = tunable(
        DEFAULT_SEARCH_AHEAD_M, "projection: how far ahead of the last match to search", "m",
        min=0.1, max=200.0,
    )

    def __post_init__(self) -> None:
        check_config(self)


class PreviewComputer:
    """Turns (pose, path, last hint) into :class:`PreviewInfo`; stateless between calls."""

    def __init__(self, config: PreviewConfig | None = None, fuzzy: FuzzyPreviewConfig | None = None) -> None:
        self.config = config or PreviewConfig()
        self.fuzzy = FuzzyPreview(fuzzy)

    def compute(
        self,
        path: ReferencePath,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        hint_arc_length_m: float | None = None,
    ) -> PreviewInfo:
        """The preview for one pose. Pass the previous result's ``arc_length_m`` as the hint
        (None after a new path: then the whole path is searched)."""
        if not (math.isfinite(x_m) and math.isfinite(y_m) and math.isfinite(yaw_rad)):
            raise ValueError(f"pose must be finite, got x={x_m}, y={y_m}, yaw={yaw_rad}")
        cfg = self.config
        proj = path.project(
            x_m,
            y_m,
            yaw_rad,
            hint_arc_length_m,
            search_back_m=cfg.search_back_m,
            search_ahead_m=cfg.search_ahead_m,
        )
        here = path.point_at(proj.arc_length_m)
        reference_speed = here.speed_mps
        window = max(cfg.curvature_lookahead_time_s * abs(reference_speed), cfg.min_curvature_lookahead_m)
        curvature_ahead = path.max_abs_curvature(proj.arc_length_m, proj.arc_length_m + window)
        preview_time = self.fuzzy.preview_time_s(abs(proj.lateral_deviation_m), curvature_ahead)
        preview_distance = max(preview_time * abs(reference_speed), cfg.min_preview_distance_m)
        preview_arc = proj.arc_length_m + preview_distance
        _, lateral_offset = path.point_in_body_frame(preview_arc, x_m, y_m, yaw_rad, extrapolate=True)
        return PreviewInfo(
            preview_time_s=preview_time,
            preview_distance_m=preview_distance,
            arc_length_m=proj.arc_length_m,
            lateral_deviation_m=proj.lateral_deviation_m,
            heading_error_rad=proj.heading_error_rad,
            curvature_at_vehicle_1pm=proj.curvature_1pm,
            # Beyond the path's end the preview point runs straight on: curvature 0 there.
            curvature_at_preview_1pm=path.curvature_at(preview_arc)
            if preview_arc <= path.length_m
            else 0.0,
            preview_lateral_offset_m=lateral_offset,
            reference_speed_mps=reference_speed,
            reference_acceleration_mps2=here.acceleration_mps2,
        )
