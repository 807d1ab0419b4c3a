"""Names of the MJCF elements that code touches (assets/*.xml). Resolve them to ids once."""

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
ARM_ACTUATORS = tuple(f"act_joint{i}" for i in range(1, 8))
SPINDLE_JOINT = "spindle_joint"
SPINDLE_ACTUATOR = "act_spindle"
WORKPIECE_JOINT = "workpiece_slide"
WORKPIECE_BODY = "workpiece"
"""The spring-mounted contact plate; its body_pos / body_quat follow the part's surface under
the head every physics step."""
WORKPIECE_GEOM = "workpiece_surface"
HEAD_GEOM = "head"
CONTACT_PAIR = "head_workpiece"
"""The explicit head-workpiece contact pair: the cell's only contact; holds its friction."""
TOOL_BODY = "tool"
"""The body that carries the tool below the F/T sensor; its subtree is what the sensor weighs."""
FT_SITE = "ft_site"
TCP_SITE = "tcp"
FORCE_SENSOR = "ft_force"
TORQUE_SENSOR = "ft_torque"
