"""The tool's pose along the path and what a real cell gets wrong about the tool and the part:
the commanded tool orientation (`CellConfig.tool_axis`), the gravity compensation's estimate
of the tool, and the part's fixture error (numpy or jax.numpy, `xp`).

Frames: the TCP and sensor frames share their orientation (both sites sit on the tool's
housing); their z axis points along the tool into the work. A part's normal points out of it.
"""

from __future__ import annotations

import numpy as np

from grind_mjx.task import surfaces
from grind_mjx.task.arrays import cross
from grind_mjx.task.config import CellConfig

FEED_DIRECTION_SPAN_M = 0.001
"""The feed direction for the lead and tilt angles is the path's chord over +-this arc (m):
at a corner of the path in xy it turns over 2 mm instead of at once."""
FIXTURE_PIVOT_M = (surfaces.PART_CENTRE_XY_M[0], surfaces.PART_CENTRE_XY_M[1], 0.15)
"""A fixture's tilt turns the part about this world point (m): its centre on the mount."""


def _unit(v, xp):
    return v / xp.sqrt((v * v).sum(axis=-1, keepdims=True))


def _dot(a, b):
    return (a * b).sum(axis=-1, keepdims=True)


def tool_rotation(consts, params, point, feed_chord, cfg: CellConfig, xp, surface=None):
    """Commanded TCP orientation (3, 3), world, at the path point `point` (3,), the path's
    chord over +-FEED_DIRECTION_SPAN_M about it being `feed_chord` (3,) (None without a lead
    or tilt); `geometry.tool_rotation_at` finds both on a path.

    "vertical": `consts.rot_des`, the tool pointing down at its yaw. "normal": the tool's z
    along the taught part's inward normal under the path point (the episode's part without
    fixture error, as the robot's model of it), leaned by tool_lead_deg toward the feed and
    by tool_tilt_deg to its left: z = unit(n_in + tan(lead) t + tan(tilt) (t x n_in)), t the
    feed direction along the part. The tool's x is `rot_des`'s x made square to z, so the
    yaw about the tool's axis holds along the pass. The surface is C1, so the orientation
    turns without a jump at a waypoint. `surface`: None, or for one numpy episode its
    `ScalarSurface` (as `geometry.plate_at`'s).
    """
    if cfg.tool_axis == "vertical":
        return consts.rot_des
    if surface is not None:  # the twin's one episode: the same point with Python floats
        normal = xp.asarray(surface.contact_point(float(point[0]), float(point[1]),
                                                  consts.head_radius_m)[1])
    else:
        _, normal = surfaces.contact_point(consts.bank, params.part, params.relief,
                                           point[..., :2], consts.head_radius_m, xp)
    axis = -normal
    if cfg.tool_lead_deg or cfg.tool_tilt_deg:
        feed = _unit(feed_chord - _dot(feed_chord, axis) * axis, xp)
        axis = _unit(axis + np.tan(np.radians(cfg.tool_lead_deg)) * feed
                     + np.tan(np.radians(cfg.tool_tilt_deg)) * cross(feed, axis, xp), xp)
    x_ref = consts.rot_des[..., :, 0]
    x = _unit(x_ref - _dot(x_ref, axis) * axis, xp)
    return xp.stack([x, cross(axis, x, xp), axis], axis=-1)


def tool_normal_angle_deg(tool_rot, part_normal, xp):
    """The angle (degrees) between the tool's z, the third column of `tool_rot` (3, 3), and
    the part's inward normal, `-part_normal` (3,) (`part_normal` pointing out of it)."""
    cosine = -(tool_rot[..., :, 2] * part_normal).sum(axis=-1)
    return xp.degrees(xp.arccos(xp.clip(cosine, -1.0, 1.0)))


def tool_estimate(consts, params):
    """(mass (kg), centre of mass (3,) in the sensor frame (m)) that the gravity compensation
    uses this episode: the tool's true ones plus the episode's estimate errors, where drawn
    (then the mass is (1,), or (B, 1) for a batch, to broadcast against the force)."""
    mass, com = consts.tool_mass_kg, consts.tool_com_site_m
    if params.tool_mass_error_kg is not None:
        mass = mass + params.tool_mass_error_kg[..., None]
    if params.tool_com_error_m is not None:
        com = com + params.tool_com_error_m
    return mass, com


# ---------------------------------------------------------------------------------------------
# FIXTURE ERROR


def fixture_to_part(params, points_world, xp):
    """World points (3,) in the taught part's frame: where the part, sitting off its taught
    pose by the episode's fixture rotation R and shift s, has them. p_part = c + R^T (p - c - s),
    c = FIXTURE_PIVOT_M."""
    pivot = xp.asarray(FIXTURE_PIVOT_M)
    rel = points_world - pivot - params.fixture_shift_m
    return pivot + (rel[..., None, :] @ params.fixture_rot)[..., 0, :]


def fixture_to_world(params, points_part, normals_part, xp):
    """The part frame's points (3,) and normals (3,) in the world: the inverse of
    `fixture_to_part`, normals turned by R."""
    pivot = xp.asarray(FIXTURE_PIVOT_M)
    turn = lambda v: (params.fixture_rot @ v[..., :, None])[..., :, 0]  # noqa: E731
    return pivot + params.fixture_shift_m + turn(points_part - pivot), turn(normals_part)


def rotation_about_horizontal(axis_angle_rad, tilt_rad, xp):
    """(3, 3) rotation by `tilt_rad` about the horizontal axis (cos a, sin a, 0), a =
    `axis_angle_rad` (Rodrigues' formula)."""
    kx, ky = xp.cos(axis_angle_rad), xp.sin(axis_angle_rad)
    zero = xp.zeros_like(kx)
    k = xp.stack([xp.stack([zero, zero, ky], axis=-1), xp.stack([zero, zero, -kx], axis=-1),
                  xp.stack([-ky, kx, zero], axis=-1)], axis=-2)
    s, c = xp.sin(tilt_rad)[..., None, None], xp.cos(tilt_rad)[..., None, None]
    return xp.eye(3) + s * k + (1.0 - c) * (k @ k)


def in_ball(u, radius, xp):
    """A point (3,) uniform in a ball of `radius` from three U[0, 1) draws `u` (3,)."""
    z = 2.0 * u[..., 0] - 1.0
    phi = 2.0 * np.pi * u[..., 1]
    ring = xp.sqrt(xp.maximum(1.0 - z * z, 0.0))
    direction = xp.stack([ring * xp.cos(phi), ring * xp.sin(phi), z], axis=-1)
    return radius * xp.cbrt(u[..., 2])[..., None] * direction
