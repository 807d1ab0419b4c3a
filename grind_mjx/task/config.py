"""Typed configuration of the grinding cell and its task.

Every field has a unit in its name or its docstring (docs/configuration.md is generated from
them). A default is never mutated: use `dataclasses.replace` or
`grind_mjx.task.overrides.with_overrides`, which return new objects. `validate()` raises
`ValueError` naming the field and the allowed values before anything is compiled.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence, Tuple

from grind_mjx.task.part_configs import HeightmapConfig, MeshConfig, ProceduralConfig
from grind_mjx.task.removal_config import RemovalConfig
from grind_mjx.task.robot_config import RobotConfig
from grind_mjx.task.tool_checks import TOOL_AXES, validate_tool_and_fixture
from grind_mjx.task.validation import (boolean, finite, integer_in, non_negative, one_of,
                                       pair_range, positive, positive_integer)

WORKPIECES = ("planar", "curved", "ridge", "heightmap", "mesh", "procedural")
MAX_SENSOR_DELAY_STEPS = 4
"""The longest sensor delay (control periods) an episode can have: the length of the reading
buffer every episode carries, so one compiled program serves every delay."""
DEPTH_FORCE_ERROR_GAIN = 10.0
"""The gain inside `observe_depth_force_error`'s tanh: it reads 0.1 at 1 % over F*."""
OBSERVATION_MODES = ("paper", "extended", "history")
REWARD_TERMS = ("force_error", "termination", "action_rate", "force_precision", "depth_error",
                "overcut")
"""The reward's named terms (`control.reward_terms`); `reward_scales` weights them."""
REMOVAL_REWARD_TERMS = ("depth_error", "overcut")
"""The terms measured on the removal grid: a step gives them only with removal.enabled."""
REQUIRED_REWARD_TERMS = ("force_error", "termination")
"""The terms `reward_scales` must name; a term it does not name weighs 0."""
MAX_PATH_PREVIEW_STEPS = 16
"""The most control periods of the taught path an observation may preview."""
APPROACH_CONTACT_FRACTION = 0.1
"""The guarded approach (`CellConfig.approach_speed_m_per_s`) ends once the normal force first
reaches this fraction of the episode's target force."""


@dataclasses.dataclass(frozen=True)
class CellConfig:
    """The grinding cell, the episode and its randomisation (the environment's config)."""

    RETIRED_FIELDS = ("workpiece",)
    """Fields of older config files that are read and dropped: which parts a cell holds is
    `Cell.build`'s argument (train.py: ppo.workpieces; evaluate.py: --workpieces)."""
    ABSENT_FIELDS_MEAN = {"path_preview_steps": 0}
    """What a field missing from an older config file meant: the version that wrote it had no
    such field and behaved as this value does (a policy saved before the path preview existed
    reads no preview, whatever today's default)."""

    heightmap: HeightmapConfig = HeightmapConfig()
    """The user's part, the part called "heightmap"."""
    procedural: ProceduralConfig = ProceduralConfig()
    """The random parts, the part called "procedural"."""
    mesh: MeshConfig = MeshConfig()
    """A CAD part (STL, OBJ or PLY), the part called "mesh"."""
    removal: RemovalConfig = RemovalConfig()
    """Material removal (docs/removal.md); off unless asked."""
    robot: RobotConfig = RobotConfig()
    """The arm that carries the sensor and head (docs/robots.md): the Panda-like one unless
    asked."""

    tool_axis: str = "vertical"
    """One of `TOOL_AXES`. "vertical" (the default): the tool points straight down all along
    the path. "normal": at every control period the commanded tool z (into the work) is the
    taught part's inward normal under the path point, turned by tool_lead_deg and
    tool_tilt_deg, with the tool's yaw about its axis held (`control.tool_axis`); dz acts
    along the tool."""
    tool_lead_deg: float = 0.0
    """With tool_axis "normal": the tool's axis leans by this angle (degrees, in [-30, 30])
    about the axis across the feed; + leans its tip (into the work) forward along the feed."""
    tool_tilt_deg: float = 0.0
    """With tool_axis "normal": the tool's axis leans by this angle (degrees, in [-30, 30])
    about the feed direction; + leans its tip to the left of the feed (seen from above)."""
    tool_mass_error_range_kg: Tuple[float, float] = (0.0, 0.0)
    """The gravity compensation's estimate of the tool's mass is the true mass plus a draw
    from U(lo, hi) per episode (kg); the physics keeps the true mass. (0, 0): exact."""
    tool_com_error_m: float = 0.0
    """Greatest length of the error in the compensation's estimate of the tool's centre of
    mass (m): a draw uniform in a ball of this radius per episode. 0: exact."""
    fixture_tilt_range_deg: float = 0.0
    """Per episode the part sits tilted off its taught pose by U(0, this) degrees about a
    random horizontal axis through its centre on the mount; the taught path and its normals
    stay nominal. 0: no tilt."""
    fixture_shift_range_m: float = 0.0
    """Per episode the part sits shifted off its taught pose by a vector uniform in a ball of
    this radius (m). 0: no shift."""

    target_force_n: float = 10.0
    """Target normal force (N)."""
    target_force_range_n: Tuple[float, float] = (10.0, 10.0)
    """Per-episode target force drawn uniformly from this range (N); equal bounds = fixed target.
    Use observation_mode "extended" when it is a real range, so the policy sees the target."""
    stiffness_nominal_n_per_m: float = 2000.0
    """Nominal workpiece stiffness (N/m): sets the taught indentation F_target / k_nominal."""
    stiffness_range_n_per_m: Tuple[float, float] = (1000.0, 4000.0)
    """Per-episode stiffness drawn log-uniformly from this range (N/m)."""
    workpiece_damping_ratio: float = 0.7
    """Damping ratio of the workpiece's spring mount (1 kg mount mass); keeps it from ringing."""
    reteach_per_stiffness: bool = False
    """Re-teach every episode for its own stiffness (`control.reteach_for_stiffness`): start
    touching the surface, pressed F_target / k, the offset scaled by min(1, k_nominal / k).
    Off, the path is taught once for the nominal stiffness, as the paper's is: a part much
    stiffer than nominal then starts past the safety limit. The sweep always re-teaches."""
    friction_range: Tuple[float, float] = (0.2, 0.5)
    """Per-episode sliding friction coefficient between head and workpiece, uniform."""
    initial_offset_range_m: float = 0.01
    """Initial normal offset from the taught contact start, uniform in +-this (m) about
    `initial_offset_centre_m`, as in the paper."""
    initial_offset_centre_m: float = 0.0
    """Centre of the initial offset's range (m, + presses into the part): the paper's 0, or
    below 0 for passes that start off the part and touch down (the removal preset)."""
    sensor_noise_std_n: float = 0.05
    """Per-step Gaussian noise on each force component (N); torque noise is this times 0.01 m."""
    sensor_bias_range_n: float = 0.1
    """Per-episode force bias on each component at the episode's start, uniform in +-this (N)."""
    sensor_drift_range_n_per_s: float = 0.0
    """Per-episode drift rate of that bias on each force component, uniform in +-this (N/s),
    torque components that times 0.01 m: the bias changes linearly over the episode, as a
    strain-gauge sensor's does as it warms (0.05 N/s moves it up to 0.2 N in a 4 s episode)."""
    sensor_delay_range_steps: Tuple[int, int] = (0, 0)
    """Per-episode delay of the sensor's readings in whole control periods, uniform over the
    integers LOW..HIGH (at most `MAX_SENSOR_DELAY_STEPS`): the controller acts on the reading
    of that many periods before."""
    observe_sensor_delay: bool = False
    """Tell the policy the episode's sensor delay: the observation ends with one more number,
    `sensor_delay_steps / MAX_SENSOR_DELAY_STEPS` (any mode). A real cell's latency from the
    sensor to the controller is a fixed property of its hardware, measured once, as the tool's
    mass is for the gravity compensation; with it the policy need not infer the delay from
    how the force answers dz. Off (the default): the policy must be robust to every delay of
    `sensor_delay_range_steps`."""
    observe_feed_speed: bool = False
    """The observation ends with one more number: the head's feed speed over the coming
    control period over feed_speed_m_per_s (with a feed ramp it changes; a robot's planner
    knows it). Off (the default): not observed."""

    observe_part_normal: bool = False
    """The observation ends with three more numbers (`sensing.part_normal_observation`): the
    part's unit normal into it under the head in the sensor frame, its x and y (a tool square
    to the part reads 0, 0), and the newest reading's force along that normal over F_max. A
    cell has the normal from the part's model and its arm's forward kinematics. With the
    tool tilted to the part, the sensor's z reads the normal force plus friction's share along
    the tool, and the gap under a straight taught chord opens or closes at the tilt's rate;
    the depth follows the normal force. Off (the default): not observed."""

    observe_depth_force_error: bool = False
    """The observation ends with one more number (`sensing.depth_force_error`): the newest
    reading's force along the part's normal against the force for the depth F* of the period
    it closes, as tanh(10 (F_n / F* - 1)): 0.1 at 1 % too much, saturating past about 20 %.
    The force along the normal is observed already, but over F_max and spanning the landing's
    0 to F*: after the run's normalisation a 1 % error moves this entry about 5 times further
    (the removal preset's statistics). Needs observe_part_normal and removal.schedule_force.
    Off (the default): not observed."""

    feed_speed_m_per_s: float = 0.02
    """Speed of the head along the taught path (m/s)."""
    feed_acceleration_m_per_s2: float = 0.0
    """The path planner's acceleration (m/s^2): > 0, the head starts from rest, reaches
    feed_speed_m_per_s and stops at the episode's end, as a robot's planned path does (where
    constant force leaves dwell marks). 0 (the default): the feed speed from the first period."""
    approach_speed_m_per_s: float = 0.0
    """A guarded approach, as a robot program's move-until-contact: > 0, until the head first
    presses with a tenth of the target force (`APPROACH_CONTACT_FRACTION`; the
    gravity-compensated reading along the part's normal), the press moves into the part at
    this speed (m/s, at most dz_max_m per control period) whatever the controller commands;
    the controller takes over from the next period. For passes that start off the part: the
    head lands as early as its start height allows. 0 (the default): the controller acts
    from the first period."""
    spindle_speed_rad_per_s: float = 300.0
    """Spindle speed (rad/s)."""
    control_period_s: float = 0.02
    """Period of the force controller (s); a whole number of physics steps."""
    physics_timestep_s: float = 0.002
    """MuJoCo timestep (s). 2 ms keeps the arm's servos and the 30,000 N/m mount stable."""
    solver_iterations: int = 3
    """Newton iterations of the contact solver per physics step, in MJX and in the twin alike
    (4 line-search iterations each). Fewer is faster and less exact: what 1 costs in force
    and buys in speed was measured: docs/results.md, "The step's levers"."""
    episode_steps: int = 200
    """Control steps per episode (the paper's 200)."""

    dz_max_m: float = 0.0005
    """Normal compensation per control step at action +-1 (m)."""
    force_limit_n: float = 50.0
    """F_max of the observation normalisation (eq. 11) (N)."""
    torque_limit_nm: float = 5.0
    """T_max of the observation normalisation (eq. 11) (N m)."""
    safety_force_n: float = 100.0
    """The episode ends when the normal force exceeds this (N)."""
    observation_mode: str = "history"
    """One of `OBSERVATION_MODES`. "history" (the default): the last `history_length` wrench
    observations and the last `history_length` actions (7 x history_length numbers), so the
    policy sees how the force answers dz. "paper": the 6 normalised wrench components, the
    paper's state. "extended": those plus the target force over F_max and the previous
    action (8 numbers). Every mode is followed by the path preview (`path_preview_steps`):
    the paper's 6 numbers alone are `--preset paper`."""
    history_length: int = 8
    """H, the control steps of wrench and action history in observation_mode "history". 8
    (0.16 s) is what held the planar part under the tuned PI on every seed; 4 did not
    (docs/experiments.md)."""
    path_preview_steps: int = 2
    """P: when > 0, the observation ends with P + 1 numbers, the taught path's world-z motion
    over the last control period and over each of the next P, over dz_max (any mode). The
    taught path is known to the robot, and its corners are where the force is hardest to hold:
    a chord's slope changes there at once while the surface's does not. 0: no preview."""
    ik_damping: float = 0.01
    """Damping lambda of the damped-least-squares IK (m or rad)."""

    reward_scales: Tuple[Tuple[str, float], ...] = (("force_error", 1.0), ("termination", 1.0),
                                                    ("action_rate", 0.0))
    """Weight of each named reward term (`REWARD_TERMS`); the reward is their weighted sum.
    "action_rate" is -(a_t - a_(t-1))^2, the squared change of the action between control
    periods, as legged-robot trainers penalise it: 0 (the default) leaves it out.
    "force_precision" is exp(-((F - F_target) / precision_width_n)^2) in (0, 1], a kernel
    as legged-robot trainers reward velocity tracking with: steep within the tolerance band,
    flat far outside it, so it weighs a few hundredths of a newton near the target more than
    the linear term does, without the large errors of hard episodes swamping them. 0 (the
    default) leaves it out. "depth_error" (needs removal.enabled) is -|h - h*| / h*, floored
    at -max_step_penalty, h the depth the pass leaves just behind the head and h*
    removal.target_depth_um; 0 until the head has ground one patch's diameter. "overcut"
    (needs removal.enabled) is -(h_peak - h*) / h* where the period ground a cell past h*
    (h_peak the deepest cell it ground), else 0, from the first period: the gouges and the
    dwell marks at the ends as they form."""
    precision_width_n: float = 0.2
    """Width of the "force_precision" reward term's kernel (N): the paper's +-0.2 N band."""
    max_step_penalty: float = 5.0
    """Per-step force-error term is -min(|F - F_target| / F_target, this); an early termination
    costs this for every remaining step, so ending an episode never pays."""

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return int(round(self.control_period_s / self.physics_timestep_s))

    @property
    def reward_term_names(self) -> Tuple[str, ...]:
        """The terms a step gives (`control.reward_terms`): `REMOVAL_REWARD_TERMS` only with
        removal."""
        return tuple(t for t in REWARD_TERMS
                     if t not in REMOVAL_REWARD_TERMS or self.removal.enabled)

    @property
    def reward_scale_map(self) -> dict:
        """{term: weight} for every term of `REWARD_TERMS`, 0 for the ones not named."""
        return {**dict.fromkeys(REWARD_TERMS, 0.0), **dict(self.reward_scales)}

    @property
    def observation_size(self) -> int:
        return len(self.observation_layout)

    @property
    def observation_layout(self) -> Tuple[str, ...]:
        """The name of each observation entry, in order (policy.json's `observation.layout`).
        In "history" mode `[k]` counts control steps back: wrench[0] is the newest reading,
        action[1] the action applied just before it. `path_dz[j]` is the taught path's world-z
        motion (m, + up) over control period j from now, over dz_max: j = 0 is the period the
        next action acts in, j = -1 the one just done. `sensor_delay/max_delay` (with
        `observe_sensor_delay`) is the sensor's delay in control periods over
        `MAX_SENSOR_DELAY_STEPS`."""
        wrench = ("Fx/F_max", "Fy/F_max", "Fz/F_max", "Tx/T_max", "Ty/T_max", "Tz/T_max")
        preview = tuple(f"path_dz[{j}]/dz_max" for j in range(-1, self.path_preview_steps)
                        ) if self.path_preview_steps else ()
        tail = (preview + (("sensor_delay/max_delay",) if self.observe_sensor_delay else ())
                + (("feed/feed_speed",) if self.observe_feed_speed else ())
                + (("normal_x[0]", "normal_y[0]", "F_normal[0]/F_max")
                   if self.observe_part_normal else ())
                + (tuple(f"F_depth[{j}]/F_target" for j in range(self.path_preview_steps + 1))
                   if self.removal.schedule_force else ())
                + ((f"tanh({DEPTH_FORCE_ERROR_GAIN:g} (F_normal[0]/F_depth[-1] - 1))",)
                   if self.observe_depth_force_error else ()))
        if self.observation_mode == "paper":
            return wrench + tail
        if self.observation_mode == "extended":
            return wrench + ("F_target/F_max", "previous action") + tail
        steps = range(self.history_length)
        return (tuple(f"{w}[{k}]" for k in steps for w in wrench)
                + tuple(f"action[{k + 1}]" for k in steps) + tail)

    def validate(self, parts: Sequence[str] = ()) -> "CellConfig":
        """Checks every field; raises ValueError naming the field and the allowed values.
        `parts`: the parts a cell will hold (`WORKPIECES`); "heightmap" among them also
        checks `heightmap`."""
        for part in parts:
            one_of("workpiece", part, WORKPIECES)
        one_of("observation_mode", self.observation_mode, OBSERVATION_MODES)
        for name in ("target_force_n", "stiffness_nominal_n_per_m", "feed_speed_m_per_s",
                     "control_period_s", "physics_timestep_s", "dz_max_m", "force_limit_n",
                     "torque_limit_nm", "safety_force_n", "ik_damping", "max_step_penalty",
                     "precision_width_n",
                     "workpiece_damping_ratio"):
            positive(name, getattr(self, name))
        for name in ("initial_offset_range_m", "sensor_noise_std_n", "sensor_bias_range_n",
                     "sensor_drift_range_n_per_s", "spindle_speed_rad_per_s",
                     "feed_acceleration_m_per_s2"):
            non_negative(name, getattr(self, name))
        finite("initial_offset_centre_m", self.initial_offset_centre_m)
        if abs(self.initial_offset_centre_m) > 0.05:
            raise ValueError(f"initial_offset_centre_m must be in [-0.05, 0.05] m, got "
                             f"{self.initial_offset_centre_m!r}")
        pair_range("target_force_range_n", self.target_force_range_n, positive_bounds=True)
        pair_range("stiffness_range_n_per_m", self.stiffness_range_n_per_m, positive_bounds=True)
        pair_range("friction_range", self.friction_range, positive_bounds=True)
        integer_in("history_length", self.history_length, 1, 64)
        integer_in("path_preview_steps", self.path_preview_steps, 0, MAX_PATH_PREVIEW_STEPS,
                    " control periods")
        delay = self.sensor_delay_range_steps
        if (len(delay) != 2 or any(isinstance(d, bool) or not isinstance(d, int) for d in delay)
                or not 0 <= delay[0] <= delay[1] <= MAX_SENSOR_DELAY_STEPS):
            raise ValueError(f"sensor_delay_range_steps must be two integers LOW <= HIGH in "
                             f"[0, {MAX_SENSOR_DELAY_STEPS}] control periods, got {delay!r}")
        boolean("observe_sensor_delay", self.observe_sensor_delay)
        boolean("observe_feed_speed", self.observe_feed_speed)
        boolean("observe_part_normal", self.observe_part_normal)
        boolean("observe_depth_force_error", self.observe_depth_force_error)
        if self.observe_depth_force_error and not (self.observe_part_normal
                                                   and self.removal.schedule_force):
            raise ValueError("observe_depth_force_error needs observe_part_normal and "
                             "removal.schedule_force true: it is the force along the part's "
                             "normal against the force for the depth")
        integer_in("solver_iterations", self.solver_iterations, 1, 100)
        positive_integer("episode_steps", self.episode_steps)
        ratio = self.control_period_s / self.physics_timestep_s
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"control_period_s ({self.control_period_s}) must be a whole multiple >= 1 of "
                f"physics_timestep_s ({self.physics_timestep_s})")
        if self.safety_force_n <= max(self.target_force_range_n):
            raise ValueError(f"safety_force_n must exceed the largest target force "
                             f"{max(self.target_force_range_n)} N, got {self.safety_force_n}")
        names = [n for n, _ in self.reward_scales]
        if (len(set(names)) != len(names) or not set(names) <= set(REWARD_TERMS)
                or not set(REQUIRED_REWARD_TERMS) <= set(names)):
            optional = tuple(t for t in REWARD_TERMS if t not in REQUIRED_REWARD_TERMS)
            raise ValueError(f"reward_scales must name {' and '.join(REQUIRED_REWARD_TERMS)} "
                             f"once each, and may name {optional}: got {names}")
        for n, w in self.reward_scales:
            finite(f"reward_scales.{n}", w)
        for name in REMOVAL_REWARD_TERMS:
            if self.reward_scale_map[name] and not self.removal.enabled:
                raise ValueError(f"reward_scales.{name} needs removal.enabled: the depth is "
                                 "measured on the removal grid")
        if "heightmap" in parts:
            self.heightmap.validate()
        non_negative("approach_speed_m_per_s", self.approach_speed_m_per_s)
        fastest = self.dz_max_m / self.control_period_s
        if self.approach_speed_m_per_s > fastest * (1 + 1e-9):
            raise ValueError(f"approach_speed_m_per_s must be in [0, dz_max_m / "
                             f"control_period_s] = [0, {fastest:.4g}] m/s, got "
                             f"{self.approach_speed_m_per_s!r}")
        if self.feed_acceleration_m_per_s2 > 0 and self.feed_ramp_s * 2 > self.episode_s:
            raise ValueError(
                f"feed_acceleration_m_per_s2 must let the head reach feed_speed_m_per_s and stop "
                f"within the episode's {self.episode_s:g} s: at least "
                f"{2 * self.feed_speed_m_per_s / self.episode_s:.4g} m/s^2, got "
                f"{self.feed_acceleration_m_per_s2!r}")
        if "mesh" in parts:
            self.mesh.validate()
        validate_tool_and_fixture(self)
        self.procedural.validate()
        self.removal.validate()
        self.robot.validate()
        return self

    @property
    def tool_estimate_randomised(self) -> bool:
        """Whether episodes draw an error in the compensation's tool mass or centre of mass."""
        return tuple(self.tool_mass_error_range_kg) != (0.0, 0.0) or self.tool_com_error_m > 0

    @property
    def fixture_randomised(self) -> bool:
        """Whether episodes draw the part's pose off its taught one."""
        return self.fixture_tilt_range_deg > 0 or self.fixture_shift_range_m > 0

    @property
    def episode_s(self) -> float:
        """An episode's duration (s)."""
        return self.control_period_s * self.episode_steps

    @property
    def feed_ramp_s(self) -> float:
        """How long the head takes to reach the feed speed from rest (s); 0 without a ramp."""
        accel = self.feed_acceleration_m_per_s2
        return self.feed_speed_m_per_s / accel if accel > 0 else 0.0

    @property
    def episode_travel_m(self) -> float:
        """How far the head travels along the taught path in one episode (m)."""
        travel = self.feed_speed_m_per_s * self.control_period_s * self.episode_steps
        # the ramps up and down each cover half the distance the full speed would
        return travel - self.feed_speed_m_per_s * self.feed_ramp_s if self.feed_ramp_s else travel
