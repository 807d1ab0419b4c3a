"""The cell's model files and the names of the MJCF elements that code touches (assets/*.xml).
Resolve the names to ids once (`grind_mjx.twin.cell.Ids`)."""

import os

ASSETS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), "assets")
SCENE_XML = os.path.join(ASSETS_DIR, "cell.xml")
"""The cell: the arm, its F/T sensor and head, and the spring-mounted workpiece plate."""

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
ARM_ACTUATORS = tuple(f"act_joint{i}" for i in range(1, 8))
SPINDLE_ACTUATOR = "act_spindle"
WORKPIECE_JOINT = "workpiece_slide"
WORKPIECE_BODY = "workpiece"
"""The spring-mounted contact plate; its body_pos / body_quat follow the part's surface under
the head every physics step."""
HEAD_GEOM = "head"
CONTACT_PAIR = "head_workpiece"
"""The explicit head-workpiece contact pair: the cell's only contact; holds its friction."""
TOOL_BODY = "tool"
"""The body that carries the tool below the F/T sensor; its subtree is what the sensor weighs."""
FT_SITE = "ft_site"
TCP_SITE = "tcp"
FORCE_SENSOR = "ft_force"
TORQUE_SENSOR = "ft_torque"
ARM_TCP_STIFFNESS_N_PER_M = 43_000.0
"""The built-in arm's own stiffness along the tool at the TCP (N/m): its servos give way in
series with the part. tests/test_physics.py holds the model to it (assets/README.md)."""
