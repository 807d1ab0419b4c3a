"""The cell's model files and the names of the MJCF elements that code touches (assets/*.xml).
Resolve the names to ids once (`grind_mjx.twin.cell.Ids`)."""

import os

ASSETS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), "assets")
SCENE_XML = os.path.join(ASSETS_DIR, "cell.xml")
"""The scene every arm and part is attached into: options, light, floor, the contact pair."""
TOOL_XML = os.path.join(ASSETS_DIR, "grinding_tool.xml")
"""The F/T sensor, spindle and head that the cell mounts at the arm's flange."""
WORKPIECE_XML = os.path.join(ASSETS_DIR, "workpiece.xml")
"""The spring-mounted contact plate that every part is seen through."""

TOOL_PREFIX = "tool/"
WORKPIECE_PREFIX = "workpiece/"
SPINDLE_ACTUATOR = TOOL_PREFIX + "act_spindle"
WORKPIECE_JOINT = WORKPIECE_PREFIX + "slide"
WORKPIECE_BODY = WORKPIECE_PREFIX + "plate"
"""The spring-mounted contact plate; its body_pos / body_quat follow the part's surface under
the head every physics step."""
HEAD_GEOM = TOOL_PREFIX + "head"
CONTACT_PAIR = "head_workpiece"
"""The explicit head-workpiece contact pair: the cell's only contact; holds its friction."""
TOOL_BODY = TOOL_PREFIX + "housing"
"""The body that carries the tool below the F/T sensor; its subtree is what the sensor weighs."""
FT_SITE = TOOL_PREFIX + "ft_site"
TCP_SITE = TOOL_PREFIX + "tcp"
FORCE_SENSOR = TOOL_PREFIX + "ft_force"
TORQUE_SENSOR = TOOL_PREFIX + "ft_torque"
