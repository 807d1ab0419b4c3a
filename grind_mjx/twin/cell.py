"""The grinding cell as both engines see it: model, parts, ids, start postures and constants.

`Cell.build(...)` validates the config, compiles the scene, builds each part's surface data,
resolves every MJCF name to an id once, solves each part's start posture by IK and gathers the
constants that the per-step control semantics (`grind_mjx.control`) need. The MJX environment
puts this same compiled model on its device.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple, Sequence, Tuple

import mujoco
import numpy as np

from grind_mjx import control
from grind_mjx.control import removal
from grind_mjx.twin import reach, scene
from grind_mjx.task import constants, surfaces, workpieces
from grind_mjx.task.config import CellConfig
from grind_mjx.task.overrides import with_overrides
from grind_mjx.task.validation import part_weights



def tool_rotation(yaw_deg: float) -> np.ndarray:
    """Commanded TCP orientation (3, 3) in the world: tool z pointing down, its x axis at
    `yaw_deg` from world x (`robot.tool_yaw_deg`)."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    if yaw_deg % 90 == 45:  # |cos| = |sin|, which np.cos and np.sin round one ulp apart
        c, s = np.copysign(np.sqrt(0.5), c), np.copysign(np.sqrt(0.5), s)
    return np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])


class CellConstants(NamedTuple):
    """Arrays the per-step control semantics read; numpy here, jax.numpy inside the MJX env.
    P is the cell's number of parts, W the most waypoints of any part's path, n the arm's
    joints."""

    bank: surfaces.SurfaceBank  # the parts' height grids
    waypoints_xy_m: np.ndarray  # (P, W, 2) taught waypoints, world (x, y) (m)
    start_arc_m: np.ndarray  # (P,) arc length at which an episode starts (m)
    procedural: np.ndarray  # (P,) 1 where a part draws relief per episode, else 0
    part_cdf: np.ndarray  # (P,) cumulative share of each part in the episodes drawn
    nominal_press_m: float  # taught indentation F_target / k_nominal (m)
    q_start: np.ndarray  # (P, n) posture at each part's start, nominal press, no relief (rad)
    dq_dz: np.ndarray  # (P, n) d q_start / d (TCP z) (rad/m), linearised
    start_z_m: np.ndarray  # (P,) TCP z of each part's taught start without relief (m)
    head_radius_m: float
    rot_des: np.ndarray  # (3, 3)
    tool_mass_kg: float
    mount_mass_kg: float  # the spring-mounted plate body (sets the mount's damping)
    tool_com_site_m: np.ndarray  # (3,)
    ctrl_low: np.ndarray  # (n,)
    ctrl_high: np.ndarray  # (n,)
    arm_kp: np.ndarray = np.zeros(0)  # (n,) the arm servos' stiffness as built (N m/rad)
    arm_kv: np.ndarray = np.zeros(0)  # (n,) their damping as built (N m s/rad)
    arm_damping: np.ndarray = np.zeros(0)  # (n,) the arm joints' damping as built (N m s/rad)
    arm_tcp_stiffness_n_per_m: float = 0.0  # the arm's servos' stiffness along the tool at the
    # first part's start posture, in series with the part (`arm_tcp_stiffness_n_per_m`)
    dq_dpress: np.ndarray = np.zeros((0, 0))  # (P, n) with the tool along the normal:
    # d q_start / d (press along the tool) (rad/m), linearised; else empty
    removal_origin_xy_m: np.ndarray = np.zeros((1, 2))  # (P, 2) each part's removal grid's corner
    removal_cells_m: np.ndarray = np.zeros((0, 0))  # (Gy, Gx) zeros: the removal grid's shape
    removal_window_m: np.ndarray = np.zeros((0, 0))  # (Wy, Wx) zeros: a period's reach on it


@dataclasses.dataclass(frozen=True)
class Ids:
    """Ids and addresses of the named MJCF elements (see `grind_mjx.task.constants`)."""

    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_act: np.ndarray
    spindle_act: int
    workpiece_joint: int
    workpiece_qpos: int
    workpiece_dof: int
    plate_body: int  # the contact plate's body, whose pose follows the surface
    contact_pair: int
    tool_body: int
    ft_site: int
    tcp_site: int
    force_adr: int
    torque_adr: int

    def force_torque(self, sensordata):
        """(force (..., 3), torque (..., 3)) of the F/T sensor from sensordata (..., nsensordata)
        (numpy or JAX)."""
        return (sensordata[..., self.force_adr:self.force_adr + 3],
                sensordata[..., self.torque_adr:self.torque_adr + 3])

    @classmethod
    def resolve(cls, m: mujoco.MjModel, arm: scene.ArmFacts) -> "Ids":
        joints = [m.joint(n) for n in arm.joints]
        wp = m.joint(constants.WORKPIECE_JOINT)
        return cls(
            arm_qpos=np.array([j.qposadr[0] for j in joints]),
            arm_dof=np.array([j.dofadr[0] for j in joints]),
            arm_act=np.array([m.actuator(n).id for n in arm.actuators]),
            spindle_act=m.actuator(constants.SPINDLE_ACTUATOR).id,
            workpiece_joint=wp.id,
            workpiece_qpos=int(wp.qposadr[0]),
            workpiece_dof=int(wp.dofadr[0]),
            plate_body=m.body(constants.WORKPIECE_BODY).id,
            contact_pair=m.pair(constants.CONTACT_PAIR).id,
            tool_body=m.body(constants.TOOL_BODY).id,
            ft_site=m.site(constants.FT_SITE).id,
            tcp_site=m.site(constants.TCP_SITE).id,
            force_adr=int(m.sensor_adr[m.sensor(constants.FORCE_SENSOR).id]),
            torque_adr=int(m.sensor_adr[m.sensor(constants.TORQUE_SENSOR).id]),
        )


@dataclasses.dataclass(frozen=True)
class Cell:
    """A compiled cell: config, its parts, the MuJoCo model, ids and control constants.

    One cell may hold several parts (`part_names`); each episode names its own
    (`EpisodeParams.part`), and every part runs in the one model.
    """

    cfg: CellConfig
    parts: Tuple[workpieces.Part, ...]
    model: mujoco.MjModel
    ids: Ids
    consts: CellConstants
    arm: scene.ArmFacts

    @property
    def part_names(self) -> Tuple[str, ...]:
        return tuple(p.name for p in self.parts)

    def part_index(self, name: str) -> int:
        """Index of the part named `name` in this cell; ValueError naming the parts there are."""
        if name not in self.part_names:
            raise ValueError(f"part {name!r} is not in this cell; its parts: "
                             f"{list(self.part_names)}")
        return self.part_names.index(name)

    @classmethod
    def build(cls, workpiece: str = "planar", cfg: CellConfig | None = None,
              parts: Sequence[str] | None = None, weights: Sequence[float] | None = None,
              **overrides) -> "Cell":
        """Builds the cell for one workpiece, or for several `parts` drawn in proportion to
        `weights` (default: equally); `overrides` are config fields (dotted for nested)."""
        names = tuple(parts) if parts else (workpiece,)
        cfg = with_overrides(cfg or CellConfig(), overrides).validate(parts=names)
        if weights is not None:
            part_weights("part weights", list(weights), names)
        m, arm = load_model(cfg)
        head_radius = float(m.geom_size[m.geom(constants.HEAD_GEOM).id][0])
        built = tuple(workpieces.build_part(n, cfg, head_radius) for n in names)
        return cls.assemble(cfg, built, weights, (m, arm))

    @classmethod
    def assemble(cls, cfg: CellConfig, built: Sequence[workpieces.Part],
                 weights: Sequence[float] | None = None, model=None,
                 shared_removal_grid: bool = False) -> "Cell":
        """The cell of parts already built (`workpieces.build_part`, or variants of them such
        as a raster's shifted paths, `grind_mjx.twin.raster`), with a validated `cfg`.
        `model`: (MjModel, ArmFacts) when already loaded. `shared_removal_grid`: one removal
        grid origin for every part (over the (x, y) all of them reach), so that a depth grid
        carries from one part's episode to the next's."""
        m, arm = model or load_model(cfg)
        ids = Ids.resolve(m, arm)
        head_radius = float(m.geom_size[m.geom(constants.HEAD_GEOM).id][0])
        weights = np.ones(len(built)) if weights is None else np.asarray(weights, float)
        names = tuple(p.name for p in built)
        bank, waypoints_xy, start_arc, procedural = workpieces.stack_parts(built)
        data = mujoco.MjData(m)
        mujoco.mj_forward(m, data)
        site_rot = data.site_xmat[ids.ft_site].reshape(3, 3)
        com_world = data.subtree_com[ids.tool_body]
        ctrl_range = m.actuator_ctrlrange[ids.arm_act]
        count = len(built)
        consts = CellConstants(
            bank=bank, waypoints_xy_m=waypoints_xy, start_arc_m=start_arc,
            procedural=procedural, part_cdf=np.cumsum(weights) / weights.sum(),
            nominal_press_m=cfg.target_force_n / cfg.stiffness_nominal_n_per_m,
            q_start=np.zeros((count, len(arm.joints))), dq_dz=np.zeros((count, len(arm.joints))),
            start_z_m=np.zeros(count), head_radius_m=head_radius,
            rot_des=tool_rotation(cfg.robot.tool_yaw_deg),
            tool_mass_kg=float(m.body_subtreemass[ids.tool_body]),
            mount_mass_kg=float(m.body_mass[m.body(constants.WORKPIECE_BODY).id]),
            tool_com_site_m=site_rot.T @ (com_world - data.site_xpos[ids.ft_site]),
            ctrl_low=ctrl_range[:, 0].copy(), ctrl_high=ctrl_range[:, 1].copy(),
            arm_kp=m.actuator_gainprm[ids.arm_act, 0].copy(),
            arm_kv=-m.actuator_biasprm[ids.arm_act, 2].copy(),
            arm_damping=m.dof_damping[ids.arm_dof].copy())
        _check_path_lengths(consts, cfg, names)
        consts = reach.with_start_postures(m, ids, consts, arm.home_qpos_rad, cfg, names,
                                           clearance_checked=("mesh",))
        consts = consts._replace(arm_tcp_stiffness_n_per_m=reach.arm_tcp_stiffness_n_per_m(
            m, ids, consts.q_start[0]))
        if cfg.removal.enabled:
            consts = _with_removal_grid(consts, cfg, shared_removal_grid)
        return cls(cfg, tuple(built), m, ids, consts, arm)


def _check_path_lengths(consts: CellConstants, cfg: CellConfig, names: Sequence[str]) -> None:
    """ValueError naming feed_speed_m_per_s unless every part's taught path (its length along
    its chords, without relief) holds an episode's travel from its start."""
    travel = cfg.episode_travel_m
    for part, name in enumerate(names):
        path = control.episode_path(consts, control.nominal_params(part), np)
        length = float(path.cum_arc_m[-1])
        if float(path.start_arc_m) + travel > length + 1e-9:
            raise ValueError(
                f"feed_speed_m_per_s: an episode travels to arc length "
                f"{float(path.start_arc_m) + travel:.4f} m but the taught path of {name!r} is "
                f"only {length:.4f} m long; lower feed_speed_m_per_s or episode_steps, or "
                "teach a longer path")


def load_model(cfg: CellConfig) -> Tuple[mujoco.MjModel, scene.ArmFacts]:
    """The compiled cell (every part shares it), with the config's timestep and solver, and
    its arm's facts (`grind_mjx.twin.scene`)."""
    model, arm = scene.build(cfg.robot)
    model.opt.timestep = cfg.physics_timestep_s
    model.opt.iterations = cfg.solver_iterations
    return model, arm


def _with_removal_grid(consts: CellConstants, cfg: CellConfig,
                       shared: bool = False) -> CellConstants:
    """`consts` with each part's removal grid (`grind_mjx.control.removal.grid_geometry`) over
    the (x, y) its path reaches in an episode, every 0.5 mm of arc; `shared`: one grid over
    what every part's path reaches. The part's nominal path (no relief) reaches furthest:
    relief lengthens the path in z, not in (x, y)."""
    reach = []
    for part in range(len(consts.start_arc_m)):
        path = control.episode_path(consts, control.nominal_params(part), np)
        arcs = np.arange(path.start_arc_m, path.start_arc_m + cfg.episode_travel_m + 5e-4, 5e-4)
        reach.append([control.path_point(path.waypoints_m, path.cum_arc_m, a, np)[:2]
                      for a in arcs])
    size = max(len(r) for r in reach)
    reach = np.array([r + [r[-1]] * (size - len(r)) for r in reach])
    if shared:
        reach = reach.reshape(1, -1, 2)
    origin, shape = removal.grid_geometry(reach, cfg, consts.head_radius_m)
    origin = np.broadcast_to(origin, (len(consts.start_arc_m), 2)).copy()
    return consts._replace(removal_origin_xy_m=origin, removal_cells_m=np.zeros(shape),
                           removal_window_m=np.zeros(removal.window_shape(
                               shape, cfg, consts.head_radius_m)))


