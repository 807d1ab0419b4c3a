"""Checks of the tool's axis, its estimate for the gravity compensation and the fixture's
error (`CellConfig`'s tool_* and fixture_* fields): ValueError naming the field."""

from __future__ import annotations

from grind_mjx.task.validation import finite, non_negative, one_of

TOOL_AXES = ("vertical", "normal")
"""`CellConfig.tool_axis`: the tool held pointing down, or along the part's normal."""
MAX_LEAD_TILT_DEG = 30.0
"""The largest lead or tilt angle accepted (degrees)."""
MAX_MASS_ERROR_KG = 0.2
"""The largest error in the tool's mass estimate accepted, either sign (kg)."""
MAX_COM_ERROR_M = 0.05
MAX_FIXTURE_TILT_DEG = 10.0
MAX_FIXTURE_SHIFT_M = 0.01


def validate_tool_and_fixture(cfg) -> None:
    """Raises ValueError naming the first bad field of `cfg` (a `CellConfig`)."""
    one_of("tool_axis", cfg.tool_axis, TOOL_AXES)
    for name in ("tool_lead_deg", "tool_tilt_deg"):
        value = getattr(cfg, name)
        finite(name, value)
        if abs(value) > MAX_LEAD_TILT_DEG:
            raise ValueError(f"{name} must be in [-{MAX_LEAD_TILT_DEG:g}, "
                             f"{MAX_LEAD_TILT_DEG:g}] degrees, got {value!r}")
        if value and cfg.tool_axis != "normal":
            raise ValueError(f"{name} needs tool_axis 'normal' (it leans the tool off the "
                             f"part's normal), got tool_axis {cfg.tool_axis!r}")
    mass = cfg.tool_mass_error_range_kg
    if (len(mass) != 2 or any(isinstance(v, bool) or not isinstance(v, (int, float))
                              for v in mass)
            or not -MAX_MASS_ERROR_KG <= mass[0] <= mass[1] <= MAX_MASS_ERROR_KG):
        raise ValueError(f"tool_mass_error_range_kg must be two numbers LOW <= HIGH in "
                         f"[-{MAX_MASS_ERROR_KG:g}, {MAX_MASS_ERROR_KG:g}] kg, got {mass!r}")
    for name, most, unit in (("tool_com_error_m", MAX_COM_ERROR_M, "m"),
                             ("fixture_tilt_range_deg", MAX_FIXTURE_TILT_DEG, "degrees"),
                             ("fixture_shift_range_m", MAX_FIXTURE_SHIFT_M, "m")):
        value = getattr(cfg, name)
        non_negative(name, value)
        if value > most:
            raise ValueError(f"{name} must be in [0, {most:g}] {unit}, got {value!r}")
