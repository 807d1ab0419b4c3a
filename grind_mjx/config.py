"""Typed configuration for the grinding cell and task (no JAX here: the plain-MuJoCo twin uses it).

Every field has a unit in its name or its docstring. Defaults are the reference scenario of the
README ("Reference scenario"); a default is never mutated: use `dataclasses.replace` or
`with_overrides`, which return new objects. `validate()` raises `ValueError` naming the field
and the allowed range before anything is compiled.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any, Mapping, Optional, Tuple

WORKPIECES = ("planar", "curved", "heightmap", "procedural")
MAX_SENSOR_DELAY_STEPS = 4
"""The longest sensor delay (control periods) an episode can have: the length of the reading
buffer every episode carries, so one compiled program serves every delay."""
ARM_TCP_STIFFNESS_N_PER_M = 43_000.0
"""The arm's own stiffness along the tool at the TCP (N/m), measured: its servos give way in
series with the part (tests/test_physics.py, assets/README.md)."""
OBSERVATION_MODES = ("paper", "extended", "history")
REWARD_TERMS = ("force_error", "termination", "action_rate", "force_precision")
"""The reward's named terms (`control.reward_terms`); `reward_scales` weights them."""
REQUIRED_REWARD_TERMS = ("force_error", "termination")
"""The terms `reward_scales` must name; a term it does not name weighs 0."""
MAX_PATH_PREVIEW_STEPS = 16
"""The most control periods of the taught path an observation may preview."""


@dataclasses.dataclass(frozen=True)
class HeightmapConfig:
    """A user's part as a height map, used when `CellConfig.workpiece == "heightmap"`.

    The map's row index runs along world y, its column index along world x; the part is centred
    at the workpiece mount (x = 0.5 m, y = 0 m) and its lowest height sits at the mount's top.
    """

    path: str = ""
    """A 2-D `.npy` array or a grayscale PNG; values are scaled linearly to `height_range_m`."""
    extent_x_m: float = 0.16
    """Length of the part along world x (m)."""
    extent_y_m: float = 0.12
    """Width of the part along world y (m)."""
    height_range_m: float = 0.01
    """Height of the highest map value above the lowest (m)."""
    waypoints_xy_m: Tuple[Tuple[float, float], ...] = ()
    """Taught waypoints, (x, y) in the part's frame (m, origin at the part's centre); z is taken
    from the surface. At least two."""


@dataclasses.dataclass(frozen=True)
class ProceduralConfig:
    """Random smooth parts drawn at every reset (`grind_mjx.surfaces.relief_from_uniforms`),
    used when a workpiece is "procedural". Each is a sum of bumps and waves centred at the
    mount, with a taught path along x whose chords swing the open-loop force."""

    max_relief_m: float = 0.015
    """Largest height difference over a part (m); in (0, 0.03]."""
    min_radius_m: float = 0.05
    """Smallest radius of curvature anywhere on a part (m); at least 0.03 (twice the head's
    radius, so the head touches at one point)."""
    min_swing_fraction: float = 0.5
    """Without control, the taught path's chords swing the force by at least this fraction of
    target_force_n at stiffness_nominal_n_per_m; in (0, 1.5]."""
    extent_x_m: float = 0.16
    """Length of the part along world x over which bumps are placed (m)."""
    extent_y_m: float = 0.08
    """Width of the part along world y over which bumps are placed (m)."""


@dataclasses.dataclass(frozen=True)
class CellConfig:
    """The grinding cell, the episode and its randomisation (the environment's config)."""

    workpiece: str = "planar"
    """One of `WORKPIECES`: "planar", "curved", "heightmap" (see `heightmap`) or
    "procedural" (a new random part every episode, see `procedural`). `Cell.build`
    sets it; train.py and evaluate.py take their workpieces from ppo.workpieces / --workpieces."""
    heightmap: HeightmapConfig = HeightmapConfig()
    """The user's part, when `workpiece == "heightmap"`."""
    procedural: ProceduralConfig = ProceduralConfig()
    """The random parts, when `workpiece == "procedural"`."""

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
    """Initial normal offset from the taught contact start, uniform in +-this (m), as in the paper."""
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

    feed_speed_m_per_s: float = 0.02
    """Speed of the head along the taught path (m/s)."""
    spindle_speed_rad_per_s: float = 300.0
    """Spindle speed (rad/s)."""
    control_period_s: float = 0.02
    """Period of the force controller (s); a whole number of physics steps."""
    physics_timestep_s: float = 0.002
    """MuJoCo timestep (s). 2 ms keeps the arm's servos and the 30,000 N/m mount stable."""
    solver_iterations: int = 3
    """Newton iterations of the contact solver per physics step, in MJX and in the twin alike
    (4 line-search iterations each). 3 solves the contact to within 1e-4 N of a converged
    solve; 1 makes MJX's step 1.37x faster (it then runs no solver loop) for 0.024 N RMS of
    normal force against a converged solve, single periods up to about 0.4 N
    (`python bench/step_levers.py --base adopted --levers solver_1`, README "Speed")."""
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
    """"history" (the default): the last `history_length` wrench observations and the last
    `history_length` actions (7 x history_length numbers), so the policy sees how the force
    answers dz: the default run met the quality bar in 369k steps with it, against 860k with
    "paper" (README, "Speed"). "paper": the 6 normalised wrench components, the paper's state;
    "extended": those plus the target force over F_max and the previous action (8 numbers)."""
    history_length: int = 4
    """H, the control steps of wrench and action history in observation_mode "history"."""
    path_preview_steps: int = 0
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
    default) leaves it out: at 0.1 on the adaptive preset it held the middle of the sweep
    better and the stiff end worse (README, "Rewarding precision")."""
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
        tail = preview + (("sensor_delay/max_delay",) if self.observe_sensor_delay else ())
        if self.observation_mode == "paper":
            return wrench + tail
        if self.observation_mode == "extended":
            return wrench + ("F_target/F_max", "previous action") + tail
        steps = range(self.history_length)
        return (tuple(f"{w}[{k}]" for k in steps for w in wrench)
                + tuple(f"action[{k + 1}]" for k in steps) + tail)

    def validate(self) -> "CellConfig":
        """Checks every field; raises ValueError naming the field and the allowed values."""
        _one_of("workpiece", self.workpiece, WORKPIECES)
        _one_of("observation_mode", self.observation_mode, OBSERVATION_MODES)
        for name in ("target_force_n", "stiffness_nominal_n_per_m", "feed_speed_m_per_s",
                     "control_period_s", "physics_timestep_s", "dz_max_m", "force_limit_n",
                     "torque_limit_nm", "safety_force_n", "ik_damping", "max_step_penalty",
                     "precision_width_n",
                     "workpiece_damping_ratio"):
            _positive(name, getattr(self, name))
        for name in ("initial_offset_range_m", "sensor_noise_std_n", "sensor_bias_range_n",
                     "sensor_drift_range_n_per_s", "spindle_speed_rad_per_s"):
            _non_negative(name, getattr(self, name))
        _range("target_force_range_n", self.target_force_range_n, positive=True)
        _range("stiffness_range_n_per_m", self.stiffness_range_n_per_m, positive=True)
        _range("friction_range", self.friction_range, positive=True)
        _integer_in("history_length", self.history_length, 1, 64)
        _integer_in("path_preview_steps", self.path_preview_steps, 0, MAX_PATH_PREVIEW_STEPS,
                    " control periods")
        delay = self.sensor_delay_range_steps
        if (len(delay) != 2 or any(isinstance(d, bool) or not isinstance(d, int) for d in delay)
                or not 0 <= delay[0] <= delay[1] <= MAX_SENSOR_DELAY_STEPS):
            raise ValueError(f"sensor_delay_range_steps must be two integers LOW <= HIGH in "
                             f"[0, {MAX_SENSOR_DELAY_STEPS}] control periods, got {delay!r}")
        if not isinstance(self.observe_sensor_delay, bool):
            raise ValueError(f"observe_sensor_delay must be true or false, got "
                             f"{self.observe_sensor_delay!r}")
        _integer_in("solver_iterations", self.solver_iterations, 1, 100)
        if not isinstance(self.episode_steps, int) or self.episode_steps < 1:
            raise ValueError(f"episode_steps must be an integer >= 1, got {self.episode_steps!r}")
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
            _finite(f"reward_scales.{n}", w)
        if self.workpiece == "heightmap":
            if not self.heightmap.path:
                raise ValueError("heightmap.path must name a .npy or .png file when "
                                 "workpiece is 'heightmap'")
            for name in ("extent_x_m", "extent_y_m", "height_range_m"):
                _positive(f"heightmap.{name}", getattr(self.heightmap, name))
            if len(self.heightmap.waypoints_xy_m) < 2:
                raise ValueError("heightmap.waypoints_xy_m needs at least two (x, y) waypoints, "
                                 f"got {len(self.heightmap.waypoints_xy_m)}")
            for i, wp in enumerate(self.heightmap.waypoints_xy_m):
                if len(wp) != 2:
                    raise ValueError(f"heightmap.waypoints_xy_m[{i}] must be (x, y), got {wp!r}")
                for v in wp:
                    _finite(f"heightmap.waypoints_xy_m[{i}]", v)
        self._validate_procedural()
        return self

    @property
    def episode_travel_m(self) -> float:
        """How far the head travels along the taught path in one episode (m)."""
        return self.feed_speed_m_per_s * self.control_period_s * self.episode_steps

    @property
    def procedural_swing_m(self) -> float:
        """Amplitude of a procedural part's path wave (m): `SWING_MARGIN` x the chord error
        that swings the force by min_swing_fraction x target_force_n at the nominal stiffness,
        with the arm's own compliance (about 43 kN/m at the TCP) in series (x 1.1)."""
        from grind_mjx.surfaces import SWING_MARGIN

        return (SWING_MARGIN * 1.1 * self.procedural.min_swing_fraction * self.target_force_n
                / self.stiffness_nominal_n_per_m)

    def validate_procedural_parts(self) -> None:
        """Checks that the procedural limits can give the swing asked for (a procedural part
        needs this; `Cell.build` calls it for one): ValueError naming the field."""
        from grind_mjx import surfaces

        pc = self.procedural
        swing = self.procedural_swing_m
        least = 3.0 * swing  # the largest path wave's 2 x 1.3 x amplitude, and room for more
        if pc.max_relief_m < least:
            raise ValueError(
                f"procedural.max_relief_m ({pc.max_relief_m} m) must be at least 3 x the path "
                f"wave's least amplitude ({swing:.4f} m, set by procedural.min_swing_fraction x "
                f"target_force_n / stiffness_nominal_n_per_m): raise it to {least:.4f} m or "
                f"lower min_swing_fraction")
        half_wave = math.pi / surfaces.path_wave_number(swing, pc.min_radius_m)
        travel = self.episode_travel_m
        if half_wave > travel:
            raise ValueError(
                f"procedural.min_radius_m ({pc.min_radius_m} m) makes the path wave's chords "
                f"{half_wave:.3f} m long, longer than an episode's travel ({travel:.3f} m), "
                f"so an episode might see no swing; lower procedural.min_radius_m or "
                f"procedural.min_swing_fraction")

    def _validate_procedural(self) -> None:
        pc = self.procedural
        for name in ("max_relief_m", "min_radius_m", "min_swing_fraction", "extent_x_m",
                     "extent_y_m"):
            _positive(f"procedural.{name}", getattr(pc, name))
        if pc.max_relief_m > 0.03:
            raise ValueError(f"procedural.max_relief_m must be in (0, 0.03] m, got "
                             f"{pc.max_relief_m!r}")
        if pc.min_radius_m < 0.03:
            raise ValueError(f"procedural.min_radius_m must be >= 0.03 m (twice the head "
                             f"radius), got {pc.min_radius_m!r}")
        if pc.min_swing_fraction > 1.5:
            raise ValueError(f"procedural.min_swing_fraction must be in (0, 1.5], got "
                             f"{pc.min_swing_fraction!r}")


# ---------------------------------------------------------------------------------------------
# VALIDATION HELPERS


def _finite(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


def _positive(name: str, value: Any) -> None:
    _finite(name, value)
    if value <= 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")


def _non_negative(name: str, value: Any) -> None:
    _finite(name, value)
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}")


def _integer_in(name: str, value: Any, low: int, high: int, unit: str = "") -> None:
    """An int (not a bool) in [low, high]; `unit` follows the interval in the message."""
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in [{low}, {high}]{unit}, got {value!r}")


def _range(name: str, value: Any, positive: bool) -> None:
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}")
    low, high = value
    (_positive if positive else _finite)(f"{name}[0]", low)
    (_positive if positive else _finite)(f"{name}[1]", high)
    if low > high:
        raise ValueError(f"{name} must have low <= high, got {value!r}")


def _one_of(name: str, value: Any, allowed: Tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {list(allowed)}, got {value!r}")


# ---------------------------------------------------------------------------------------------
# OVERRIDES FROM PYTHON (the command line goes through tyro: grind_mjx.cli)


def flat_fields(obj: Any, prefix: str = "") -> dict:
    """Dotted name -> value for every leaf field of a (nested) config dataclass."""
    out = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(flat_fields(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = value
    return out


def _checked(name: str, value: Any, current: Any) -> Any:
    """`value` as the type of the field's current value (int -> float, list -> tuple);
    ValueError naming the field for a value of another type."""
    if isinstance(current, bool):
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be True or False, got {value!r}")
    elif isinstance(current, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name} must be an integer, got {value!r}")
    elif isinstance(current, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        return float(value)
    elif isinstance(current, tuple):
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{name} must be a list or tuple, got {value!r}")
        return _to_tuple(value)
    elif isinstance(current, str) and not isinstance(value, str):
        raise ValueError(f"{name} must be a string, got {value!r}")
    return value


def _to_tuple(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return tuple(_to_tuple(v) for v in value)
    return value


def with_overrides(obj: Any, overrides: Optional[Mapping[str, Any]]) -> Any:
    """Returns a copy of a config dataclass with fields replaced, e.g.
    `with_overrides(CellConfig(), {"target_force_n": 12, "heightmap.path": "part.npy"})`.

    Names may be dotted for nested configs; a whole nested config may be given as a dataclass.
    Unknown names and values of the wrong type raise ValueError naming the field.
    """
    if not overrides:
        return obj
    known = flat_fields(obj)
    nested: dict = {}
    direct = {}
    for name, value in overrides.items():
        if dataclasses.is_dataclass(value) and dataclasses.is_dataclass(getattr(obj, name, None)):
            direct[name] = value  # a whole nested config, e.g. heightmap=HeightmapConfig(...)
            continue
        if name not in known:
            raise ValueError(f"unknown config field {name!r}; known fields: {sorted(known)}")
        head, _, rest = name.partition(".")
        if rest:
            nested.setdefault(head, {})[rest] = value
        else:
            nested[head] = _checked(name, value, known[name])
    changes = dict(direct)
    for head, value in nested.items():
        if isinstance(value, dict):
            changes[head] = with_overrides(getattr(obj, head), value)
        else:
            changes[head] = value
    return dataclasses.replace(obj, **changes)


def with_paths_relative_to(cfg: "CellConfig", base_dir: str) -> "CellConfig":
    """`cfg` with a relative `heightmap.path` resolved against `base_dir`: a run directory
    and its exported policy keep their own copy of the user's map and name it relative to
    themselves (`training.stage_part_file`), so they stay usable when moved."""
    path = cfg.heightmap.path
    if not path or os.path.isabs(path):
        return cfg
    return dataclasses.replace(cfg, heightmap=dataclasses.replace(
        cfg.heightmap, path=os.path.join(os.path.abspath(base_dir), path)))


def to_jsonable(obj: Any) -> Any:
    """A config dataclass as nested dicts and lists (for config.json and policy.json)."""
    return json_roundtrip(dataclasses.asdict(obj))


def json_roundtrip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: json_roundtrip(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_roundtrip(v) for v in value]
    return value


def from_jsonable(cls: type, data: Mapping[str, Any]) -> Any:
    """Inverse of `to_jsonable` for a config dataclass; unknown keys raise ValueError."""
    kwargs = {}
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in data.items():
        if key not in fields:
            raise ValueError(f"unknown config field {key!r} for {cls.__name__}")
        default = getattr(cls(), key)
        if dataclasses.is_dataclass(default):
            kwargs[key] = from_jsonable(type(default), value)
        elif isinstance(default, tuple):
            kwargs[key] = _to_tuple(value)
        else:
            kwargs[key] = value
    return cls(**kwargs)
