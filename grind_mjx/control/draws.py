"""Episode randomisation: every distribution an episode is drawn from, as a map from uniform
draws (numpy's generators in the twin, JAX keys in MJX) to `EpisodeParams`."""

from __future__ import annotations

import numpy as np

from grind_mjx.control import tool_pose
from grind_mjx.control.geometry import episode_path
from grind_mjx.control.sensing import WRENCH_SCALE
from grind_mjx.control.state import EpisodeParams
from grind_mjx.task import surfaces, workpieces
from grind_mjx.task.config import CellConfig

NUM_UNIFORMS = 11 + surfaces.RELIEF_UNIFORMS
"""Uniform draws consumed by `episode_from_uniforms`."""


NUM_SENSOR_UNIFORMS = 7
"""Uniform draws consumed by `sensor_from_uniforms`: drawn apart from the others (a second
generator or key), so that adding the sensor's delay and drift left every earlier episode as
it was."""


NUM_ARM_UNIFORMS = 2
"""Uniform draws consumed by `arm_from_uniforms`, from a generator or key of their own, and
only when the arm is randomised (`RobotConfig.randomised`): every other episode is as it was."""


def episode_from_uniforms(u, cfg: CellConfig, consts, xp, part=None) -> EpisodeParams:
    """Maps `NUM_UNIFORMS` draws from U[0, 1) to one episode's parameters (on part index
    `part` if given, else on a part drawn from the cell's mix).

    Distributions (all independent):
      offset_m          ~ initial_offset_centre_m + U(-initial_offset_range_m, +)
      stiffness_n_per_m ~ log-uniform over stiffness_range_n_per_m
      friction          ~ U(friction_range)
      target_force_n    ~ U(target_force_range_n)
      sensor_bias       ~ U(-sensor_bias_range_n, +) per force component, that times 0.01 m for
                          the torque components
      part              ~ the cell's part mix (`consts.part_cdf`, cumulative weights)
      relief            ~ `surfaces.relief_from_uniforms` for a procedural part, else none
    With `cfg.reteach_per_stiffness` the offset is then re-taught for the stiffness drawn
    (`reteach_for_stiffness`).
    """
    k_lo, k_hi = cfg.stiffness_range_n_per_m
    mu_lo, mu_hi = cfg.friction_range
    f_lo, f_hi = cfg.target_force_range_n
    bias_scale = xp.asarray(WRENCH_SCALE) * cfg.sensor_bias_range_n
    if part is None:
        part = xp.sum(u[10] >= consts.part_cdf[:-1]).astype(xp.int32)
    params = EpisodeParams(
        offset_m=cfg.initial_offset_centre_m + (2 * u[0] - 1) * cfg.initial_offset_range_m,
        stiffness_n_per_m=xp.exp(xp.log(k_lo) + u[1] * (xp.log(k_hi) - xp.log(k_lo))),
        friction=mu_lo + u[2] * (mu_hi - mu_lo),
        target_force_n=f_lo + u[3] * (f_hi - f_lo),
        sensor_bias=(2 * u[4:10] - 1) * bias_scale,
        part=part,
        relief=procedural_relief(u[11:], cfg, xp) * consts.procedural[part],
    )
    return reteach_for_stiffness(params, consts, cfg, xp) if cfg.reteach_per_stiffness else params


def sensor_from_uniforms(params: EpisodeParams, u, cfg: CellConfig, xp) -> EpisodeParams:
    """`params` with the sensor's delay and drift drawn from `NUM_SENSOR_UNIFORMS` uniforms:

      sensor_delay_steps ~ uniform over the integers of sensor_delay_range_steps
      sensor_drift       ~ U(-sensor_drift_range_n_per_s, +) per force component, that times
                           0.01 m for the torque components
    """
    lo, hi = cfg.sensor_delay_range_steps
    delay = xp.minimum(lo + xp.floor(u[0] * (hi - lo + 1)), hi).astype(xp.int32)
    scale = xp.asarray(WRENCH_SCALE) * cfg.sensor_drift_range_n_per_s
    return params._replace(sensor_delay_steps=delay, sensor_drift=(2 * u[1:7] - 1) * scale)


def arm_from_uniforms(params: EpisodeParams, u, cfg: CellConfig, xp) -> EpisodeParams:
    """`params` with the arm drawn from `NUM_ARM_UNIFORMS` uniforms:

      arm_gain_scale    ~ log-uniform over robot.servo_gain_scale_range
      arm_damping_scale ~ log-uniform over robot.joint_damping_scale_range
    """
    def log_uniform(v, bounds):
        lo, hi = bounds
        return xp.exp(xp.log(lo) + v * (xp.log(hi) - xp.log(lo)))

    return params._replace(
        arm_gain_scale=log_uniform(u[0], cfg.robot.servo_gain_scale_range),
        arm_damping_scale=log_uniform(u[1], cfg.robot.joint_damping_scale_range))


NUM_TOOL_FIXTURE_UNIFORMS = 9
"""Uniform draws consumed by `tool_and_fixture_from_uniforms`, from a generator or key of their
own, and only where the config asks for a tool estimate error or a fixture error: every other
episode is as it was."""


def tool_and_fixture_from_uniforms(params: EpisodeParams, u, cfg: CellConfig,
                                   xp) -> EpisodeParams:
    """`params` with what a real cell gets wrong drawn from `NUM_TOOL_FIXTURE_UNIFORMS`
    uniforms, each pair of fields only where its config asks (`cfg.tool_estimate_randomised`,
    `cfg.fixture_randomised`):

      tool_mass_error_kg ~ U(tool_mass_error_range_kg)
      tool_com_error_m   ~ uniform in a ball of radius tool_com_error_m (sensor frame)
      fixture_rot        ~ a tilt of U(0, fixture_tilt_range_deg) about a horizontal axis at
                           a uniform angle (`tool_pose.rotation_about_horizontal`)
      fixture_shift_m    ~ uniform in a ball of radius fixture_shift_range_m (world)
    """
    if cfg.tool_estimate_randomised:
        lo, hi = cfg.tool_mass_error_range_kg
        params = params._replace(tool_mass_error_kg=lo + u[0] * (hi - lo),
                                 tool_com_error_m=tool_pose.in_ball(u[1:4],
                                                                    cfg.tool_com_error_m, xp))
    if cfg.fixture_randomised:
        tilt = np.radians(cfg.fixture_tilt_range_deg) * u[5]
        params = params._replace(
            fixture_rot=tool_pose.rotation_about_horizontal(2.0 * np.pi * u[4], tilt, xp),
            fixture_shift_m=tool_pose.in_ball(u[6:9], cfg.fixture_shift_range_m, xp))
    return params


def reteach_for_stiffness(params: EpisodeParams, consts, cfg: CellConfig, xp) -> EpisodeParams:
    """The episode re-taught for its own stiffness: it starts where a controller can hold the
    force on any part from 300 to 30,000 N/m.

    The head starts touching the undeformed surface, pressed by that part's indentation
    F_target / k plus the episode's offset scaled to the same force disturbance as at the
    nominal stiffness (x min(1, k_nominal / k)). Without this a stiff part starts far past the
    safety limit: the press taught for the nominal part (F_target / k_nominal) and, on a curved
    part, the taught chord's start a few mm below the surface, are each over 100 N at
    30,000 N/m. Used by the sweep (`streams.at_stiffnesses`) and, with
    `cfg.reteach_per_stiffness`, by every episode drawn.
    """
    k, k_nom = params.stiffness_n_per_m, cfg.stiffness_nominal_n_per_m
    part = xp.asarray(params.part).astype(xp.int32)  # a drawn numpy index may be an int
    depth = episode_path(consts, params._replace(part=part), xp).start_depth_m
    reteach = cfg.target_force_n / k - cfg.target_force_n / k_nom
    offset = reteach - depth + params.offset_m * xp.minimum(1.0, k_nom / k)
    return params._replace(offset_m=offset)


def procedural_relief(u, cfg: CellConfig, xp):
    """A procedural part's relief (NUM_RELIEF_TERMS, 4) from `surfaces.RELIEF_UNIFORMS` draws,
    within the config's relief and curvature limits (`surfaces.relief_from_uniforms`)."""
    pc = cfg.procedural
    centre = np.asarray(surfaces.PART_CENTRE_XY_M)
    swing = workpieces.procedural_swing_m(cfg)
    start_x = float(surfaces.procedural_path(centre, swing, pc.min_radius_m,
                                             cfg.episode_travel_m, np)[0, 0])
    return surfaces.relief_from_uniforms(
        u, centre, np.array([pc.extent_x_m / 2, pc.extent_y_m / 2]), pc.max_relief_m,
        pc.min_radius_m, swing, start_x, xp)
