"""The contract between the tracker node and a path-tracking controller (CC, MPC, or yours).

A controller is a plain object with a ``name``, ``reset`` and ``step``; the tracker node builds
:class:`TrackingInput` from the odometry sample and the PreviewState of the same stamp, calls
``step`` once per sample, and publishes the :class:`TrackingOutput`. To add a controller,
implement :class:`PathTracker` and register a :class:`ControllerPlugin` for it as a Python entry
point of group ``fdwev.controllers`` (:data:`PLUGIN_GROUP`) in your own package; the tracker node
finds it at start and the ``controller`` parameter can then name it, live.
"""

from __future__ import annotations

import operator
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from fdwev_common.lateral_model import AxleSteering
from fdwev_common.path_geometry import ReferencePath
from fdwev_common.vehicle_params import VehicleParams


@dataclass(frozen=True)
class PreviewInfo:
    """The fuzzy preview's output for one sample (the content of fdwev_msgs/PreviewState)."""

    preview_time_s: float
    preview_distance_m: float
    arc_length_m: float
    #: Vehicle offset from the path, REP-103 sign (positive: vehicle left of the path).
    lateral_deviation_m: float
    #: Vehicle yaw minus path yaw.
    heading_error_rad: float
    curvature_at_vehicle_1pm: float
    curvature_at_preview_1pm: float
    #: Lateral position of the path point L_eff ahead, in the vehicle frame (y_L2).
    preview_lateral_offset_m: float
    reference_speed_mps: float
    reference_acceleration_mps2: float


#: The names of :class:`PreviewInfo`'s fields (the PreviewState's fields of the same names).
PREVIEW_FIELDS = tuple(PreviewInfo.__dataclass_fields__)
#: The values of those fields of a PreviewInfo, or of a decoded PreviewState, in that order.
preview_values = operator.attrgetter(*PREVIEW_FIELDS)


@dataclass(frozen=True)
class TrackingInput:
    """Everything a controller may use on one tick, all from the same odometry stamp."""

    stamp_s: float
    x_m: float
    y_m: float
    yaw_rad: float
    #: Body-frame velocities and yaw rate (odometry twist in base_link).
    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float
    preview: PreviewInfo
    path: ReferencePath


@dataclass(frozen=True)
class TrackingOutput:
    """One controller tick's result; the node adds the steering ratio and the rate limit."""

    front_wheel_angle_rad: float
    curvature_1pm: float
    solver_status: str = "ok"
    iterations: int = 0
    fallback_used: bool = False
    active_constraints: tuple[str, ...] = field(default_factory=tuple)
    cost: float = 0.0
    #: The rear axle's single-track angle (0 in front mode; q(V) delta_f in four_wheel mode, or
    #: the MPC's own with free rear steering).
    rear_wheel_angle_rad: float = 0.0


class PathTracker(Protocol):
    """A path-tracking controller."""

    name: str

    def reset(self, front_wheel_angle_rad: float) -> None:
        """Forget the history and continue from this front wheel angle (bumpless switch)."""

    def step(self, inp: TrackingInput) -> TrackingOutput:
        """Compute the front wheel angle for one sample. Must not return NaN."""


class SteeringModeAware(Protocol):
    """A tracker that models the chassis' steering mode (CC and MPC). The tracker node calls
    ``set_steering`` at start and on a mode change (keeping the tracker's state: bumpless); a
    tracker without it is only run in ``front`` mode (the node refuses the others for it)."""

    def set_steering(self, steering: AxleSteering) -> None:
        """Use the model of this steering mode from the next step on; ValueError if it cannot."""


#: Entry-point group under which packages register path trackers for the tracker node.
PLUGIN_GROUP = "fdwev.controllers"


@dataclass(frozen=True)
class ControllerPlugin:
    """A path tracker for the tracker node: CC and MPC are two, another package adds its own as
    an entry point whose name becomes a value of the node's ``controller`` parameter::

        [project.entry-points."fdwev.controllers"]
        pure_pursuit = "my_package.pure_pursuit:PLUGIN"   # PLUGIN = ControllerPlugin(...)

    ``build(vehicle, config)`` makes the tracker. ``config_class`` is a frozen dataclass whose
    fields are declared with :func:`fdwev_common.param_schema.tunable` (default, description,
    unit, range or choices; ``__post_init__`` calls ``check_config``): the node declares one
    ``<name>.<field>`` parameter per tunable, builds ``config`` from their values and fills its
    :func:`~fdwev_common.param_schema.from_model` fields from the vehicle file and the scenario.
    Without a ``config_class``, ``config`` is None.

    ``check(vehicle, config, steering)``, where given, says without a build why the tracker would
    refuse ``vehicle``, ``config`` or the chassis' ``steering`` (one line; "" if it would not): the
    launcher's check before a run uses it instead of a build, which may take long (the MPC's
    loads numba). Without it, the launcher builds the tracker to check.
    """

    build: Callable[[VehicleParams, Any], PathTracker]
    config_class: type | None = None
    check: Callable[[VehicleParams, Any, AxleSteering], str] | None = None
