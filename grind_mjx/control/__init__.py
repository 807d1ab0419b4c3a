"""Control semantics, written once for numpy and jax.numpy (`xp`): imports task/ only, never JAX.

Each function takes the array module `xp` (`numpy` or `jax.numpy`), so the MJX environment and
the C-MuJoCo twin run the very same code: path, gravity compensation (eq. 1), observation
(eq. 11), reward (eq. 12), episode randomisation and the damped-least-squares IK. Every
function works on one episode or on a batch: arrays carry any leading batch shape B before
the shapes their docstrings give (the MJX environment vmaps one episode; the batched twin
passes B = (n,)).

Frames: the sensor (and TCP) frame's z axis points along the tool, into the workpiece. The
tool points down, or with `tool_axis` "normal" along the part's normal (`tool_pose`); the
normal force is the compensated force along the surface normal under the head
(`force_along_normal`), positive when the head presses: on a flat part, the sensor's z.

This namespace gathers the public names of its modules (`state`, `draws`, `geometry`,
`tool_pose`, `sensing`, `reward`, `step`); `streams` (the named episode sets) and
`classical` (the PI baselines) are imported as modules.
"""

from grind_mjx.control.draws import (NUM_ARM_UNIFORMS, NUM_SENSOR_UNIFORMS,
                                     NUM_TOOL_FIXTURE_UNIFORMS, NUM_UNIFORMS,
                                     arm_from_uniforms, episode_from_uniforms,
                                     procedural_relief, reteach_for_stiffness,
                                     sensor_from_uniforms, tool_and_fixture_from_uniforms)
from grind_mjx.control.geometry import (NULLSPACE_GAIN, dls_ik, episode_path, orientation_error,
                                        feed_speed_m_per_s, path_and_start_contact, path_arc_m,
                                        part_contact, path_point, plate_at,
                                        plate_frames, tcp_target, tool_rotation_at,
                                        touch_tcp_z)
from grind_mjx.control.reward import reward_terms, total_reward
from grind_mjx.control.sensing import (GRAVITY_M_PER_S2, PRIVILEGED_LAYOUT, WRENCH_SCALE,
                                       compensate_gravity, force_along_normal, normalised_wrench,
                                       observe, path_preview, privileged_state, push_newest,
                                       sensed_observation, sensor_errors, to_frame)
from grind_mjx.control.state import (ControlState, EpisodeParams, Path, as_params,
                                     nominal_params, params_from_dict, params_to_dict,
                                     stack_params)
from grind_mjx.control.step import (applied_action, apply_action, arm_fields, finish_step,
                                    initial_control_state, initial_posture, interpolate_command,
                                    joint_command, mount_damping, physics_finite,
                                    pose_ik, tcp_command)

from grind_mjx.control.tool_pose import (tool_estimate, tool_normal_angle_deg,
                                         tool_rotation)

__all__ = [
    "NUM_ARM_UNIFORMS",
    "NUM_TOOL_FIXTURE_UNIFORMS",
    "tool_and_fixture_from_uniforms",
    "part_contact",
    "tool_rotation_at",
    "tool_estimate",
    "tool_normal_angle_deg",
    "tool_rotation",
    "arm_from_uniforms",
    "arm_fields",
    "NUM_SENSOR_UNIFORMS",
    "NUM_UNIFORMS",
    "episode_from_uniforms",
    "procedural_relief",
    "reteach_for_stiffness",
    "sensor_from_uniforms",
    "NULLSPACE_GAIN",
    "dls_ik",
    "episode_path",
    "orientation_error",
    "feed_speed_m_per_s",
    "path_and_start_contact",
    "path_arc_m",
    "path_point",
    "plate_at",
    "plate_frames",
    "sensor_errors",
    "tcp_target",
    "touch_tcp_z",
    "reward_terms",
    "total_reward",
    "GRAVITY_M_PER_S2",
    "PRIVILEGED_LAYOUT",
    "WRENCH_SCALE",
    "compensate_gravity",
    "force_along_normal",
    "normalised_wrench",
    "observe",
    "path_preview",
    "privileged_state",
    "push_newest",
    "sensed_observation",
    "to_frame",
    "ControlState",
    "EpisodeParams",
    "Path",
    "as_params",
    "nominal_params",
    "params_from_dict",
    "params_to_dict",
    "stack_params",
    "applied_action",
    "apply_action",
    "finish_step",
    "initial_control_state",
    "initial_posture",
    "interpolate_command",
    "joint_command",
    "pose_ik",
    "tcp_command",
    "mount_damping",
    "physics_finite",
]
