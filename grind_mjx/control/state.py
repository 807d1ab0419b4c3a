"""What an episode is: its randomised parameters, its taught path and the controller's state.

Every array may carry leading batch axes B before the shapes given (see `grind_mjx.control`).
"""

from __future__ import annotations

from typing import Any, Dict, NamedTuple, Sequence

import numpy as np

from grind_mjx.task import surfaces


class EpisodeParams(NamedTuple):
    """What one episode's randomisation drew. Scalars, except `sensor_bias` (6,) (N, N m),
    `relief` (NUM_RELIEF_TERMS, 4) and `sensor_drift` (6,) (N/s, N m/s)."""

    offset_m: object
    """Initial normal offset from the taught contact start (m, + presses deeper)."""
    stiffness_n_per_m: object
    friction: object
    target_force_n: object
    sensor_bias: object
    part: object = 0
    """Index of the episode's part in its cell's `Cell.part_names`."""
    relief: object = None
    """The episode's relief terms (`grind_mjx.task.surfaces`); None (no relief) for a fixed part."""
    sensor_delay_steps: object = 0
    """Control periods between a sensor reading and the observation that carries it."""
    sensor_drift: object = None
    """Rate at which the sensor bias changes (N/s; N m/s for the torques); None: no drift."""
    arm_gain_scale: object = None
    """Factor on the arm servos' kp and kv this episode (`robot.servo_gain_scale_range`);
    None: the arm as built. None leaves no array in a traced program, so a cell without arm
    randomisation compiles the program it always did."""
    arm_damping_scale: object = None
    """Factor on the arm joints' damping this episode (`robot.joint_damping_scale_range`);
    None: the arm as built."""
    tool_mass_error_kg: object = None
    """The gravity compensation's error in the tool's mass this episode (kg,
    `tool_mass_error_range_kg`); None (with `tool_com_error_m`): the estimate is exact."""
    tool_com_error_m: object = None
    """(3,) its error in the tool's centre of mass, sensor frame (m, `tool_com_error_m`)."""
    fixture_rot: object = None
    """(3, 3) the part's rotation off its taught pose about `tool_pose.FIXTURE_PIVOT_M`
    (`fixture_tilt_range_deg`); None (with `fixture_shift_m`): the part sits as taught."""
    fixture_shift_m: object = None
    """(3,) the part's shift off its taught pose, world (m, `fixture_shift_range_m`)."""


def as_params(params: EpisodeParams, xp, dtype) -> EpisodeParams:
    """`params` as arrays of `dtype` (the part index and the delay as int32), a missing relief
    and drift as zeros."""
    relief = surfaces.zero_relief(xp) if params.relief is None else params.relief
    drift = xp.zeros(6) if params.sensor_drift is None else params.sensor_drift
    floats = [xp.asarray(p, dtype=dtype) for p in params[:5]]
    return EpisodeParams(*floats, part=xp.asarray(params.part).astype(xp.int32),
                         relief=xp.asarray(relief, dtype=dtype),
                         sensor_delay_steps=xp.asarray(params.sensor_delay_steps).astype(
                             xp.int32),
                         sensor_drift=xp.asarray(drift, dtype=dtype),
                         arm_gain_scale=_optional(params.arm_gain_scale, xp, dtype),
                         arm_damping_scale=_optional(params.arm_damping_scale, xp, dtype),
                         tool_mass_error_kg=_optional(params.tool_mass_error_kg, xp, dtype),
                         tool_com_error_m=_optional(params.tool_com_error_m, xp, dtype),
                         fixture_rot=_optional(params.fixture_rot, xp, dtype),
                         fixture_shift_m=_optional(params.fixture_shift_m, xp, dtype))


def _optional(value, xp, dtype):
    return None if value is None else xp.asarray(value, dtype=dtype)


def nominal_params(part: int = 0) -> EpisodeParams:
    """An episode on part index `part` with nothing drawn (no offset, bias, relief or delay),
    as numpy float64: what the taught path and the start posture are built from."""
    return as_params(EpisodeParams(0.0, 0.0, 0.0, 0.0, np.zeros(6), part=part), np, np.float64)


def stack_params(params: Sequence[EpisodeParams], dtype=np.float64) -> EpisodeParams:
    """Episodes' parameters as one batch: every field a numpy array with a leading (n,) axis,
    floats of `dtype`, the part index and the delay int32 (`as_params`)."""
    rows = [as_params(p, np, dtype) for p in params]

    def stacked(i):
        if all(r[i] is None for r in rows):  # an optional field none of them has
            return None
        return np.stack([np.asarray(1.0, dtype) if r[i] is None else np.asarray(r[i])
                         for r in rows])

    return EpisodeParams(*(stacked(i) for i in range(len(EpisodeParams._fields))))


def params_to_dict(params: EpisodeParams) -> Dict[str, Any]:
    """One episode's parameters as JSON-ready {field name: number or nested list}: how they
    cross a process boundary (`params_from_dict` reads them back by name, so the order of
    the fields never matters)."""
    p = as_params(params, np, np.float64)
    return {name: None if value is None else np.asarray(value).tolist()
            for name, value in zip(EpisodeParams._fields, p)}


def params_from_dict(data: Dict[str, Any]) -> EpisodeParams:
    """Inverse of `params_to_dict`; a missing or unknown field raises ValueError naming it."""
    fields = set(EpisodeParams._fields)
    unknown, missing = set(data) - fields, fields - set(data)
    if unknown or missing:
        raise ValueError(f"EpisodeParams fields: unknown {sorted(unknown)}, missing "
                         f"{sorted(missing)}")
    return EpisodeParams(**data)


class Path(NamedTuple):
    """An episode's taught path on its part (m): waypoints (W, 3) with their z on the surface,
    arc length (W,) at each, the start's arc length, and how far the start lies below the
    undeformed surface (a chord's sagitta on a curved part, 0 on a planar one)."""

    waypoints_m: object
    cum_arc_m: object
    start_arc_m: object
    start_depth_m: object


class ControlState(NamedTuple):
    """The controller-side state of one episode (scalars unless noted)."""

    step: object
    """Control steps taken so far."""
    press_m: object
    """Accumulated compensation u = sum of dz (m, + presses deeper)."""
    prev_action: object
    """The last action applied, clipped to [-1, 1] (0 before the first)."""
    action_change: object
    """That action less the one before it (the first action less 0)."""
    params: EpisodeParams
    path: Path
    plate_point: object
    """(3,) the contact plate's point at the current arc (world, m): the last period's end."""
    plate_normal: object
    """(3,) the plate's normal there (world, unit)."""
    wrench_history: object
    """(H, 6) the last H normalised wrench observations, newest first ("history" mode;
    H = 0 in the other modes)."""
    action_history: object
    """(H,) the last H actions, newest first."""
    sensor_buffer: object
    """(MAX_SENSOR_DELAY_STEPS + 1, 6) the sensor's last normalised readings, newest first:
    the observation carries the one `params.sensor_delay_steps` back."""
    removal: object = None
    """The episode's `grind_mjx.control.removal.RemovalState`; None with removal off."""
    landed: object = None
    """Whether the head has pressed with `APPROACH_CONTACT_FRACTION` of the target force yet
    (bool), which ends the guarded approach; None without one (`approach_speed_m_per_s` 0)."""
