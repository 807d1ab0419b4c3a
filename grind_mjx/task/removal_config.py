"""Configuration of the material-removal model (`CellConfig.removal`).

The model and the sources of its defaults are in docs/removal.md. In short: Preston's law,
volume per second = k_p F_n v_c, spread over a Hertz patch of the compliant head, onto a depth
grid that the contact then sees.
"""

from __future__ import annotations

import dataclasses

from grind_mjx.task.validation import boolean, finite, positive

PRESTON_COEFFICIENT_PER_PA = {"steel": 1.0e-11, "aluminium": 4.0e-11}
"""k_p ~ (F_t / F_n) / e_c: a force ratio of 0.4 over a specific grinding energy e_c of
40 J/mm^3 for steel and 10 J/mm^3 for aluminium (docs/removal.md)."""


@dataclasses.dataclass(frozen=True)
class RemovalConfig:
    """Material removal by Preston's law over a Hertz contact patch (docs/removal.md)."""

    enabled: bool = False
    """Simulate removal: every episode carries a depth grid that the contact sees. Off in
    training unless asked (the default run is unchanged); evaluate.py turns it on."""
    preston_coefficient_per_pa: float = PRESTON_COEFFICIENT_PER_PA["steel"]
    """k_p (1/Pa = m^3/J): volume removed per unit of normal force x cutting distance. Steel
    1e-11, aluminium 4e-11 (`PRESTON_COEFFICIENT_PER_PA`)."""
    contact_modulus_pa: float = 1.0e7
    """E* of the head on the part (Pa): a rubber-backed head of Young's modulus 7.5 MPa,
    incompressible (E / (1 - 0.5^2)), on a rigid part. Sets the Hertz patch's radius."""
    lead_angle_deg: float = 30.0
    """Inclination of the spindle from the surface normal (degrees), held by the grinding
    pose: the ball head cuts at omega x R sin(lead) where it touches. In (0, 90]."""
    cell_size_m: float = 0.0004
    """Side of the depth grid's square cells (m); the patch's radius is about 2 mm at 10 N."""
    target_depth_um: float = 0.0
    """h*, the depth per pass the "depth_error" reward term and the removal figures judge
    against (um); 0: the depth the episode's target force leaves on flat stock."""
    schedule_force: bool = False
    """Aim the force at the depth: the "force_error" reward term measures the force against
    F*, the force that leaves the target depth in each period given the feed and the part's
    curvature along the path (`grind_mjx.control.depth_schedule`), and the observation ends
    with F* over the target force for the coming period and the `path_preview_steps` after it
    ("F_depth[j]/F_target"). A cell knows F*
    before the pass, from its path planner and the part's model."""

    def validate(self) -> "RemovalConfig":
        """Raises ValueError naming the field (`removal.<name>`) and what it allows."""
        boolean("removal.enabled", self.enabled)
        boolean("removal.schedule_force", self.schedule_force)
        if self.schedule_force and not self.enabled:
            raise ValueError("removal.schedule_force needs removal.enabled: the force for the "
                             "depth is Preston's law's, on the removal model")
        for name in ("preston_coefficient_per_pa", "contact_modulus_pa", "cell_size_m"):
            positive(f"removal.{name}", getattr(self, name))
        finite("removal.lead_angle_deg", self.lead_angle_deg)
        finite("removal.target_depth_um", self.target_depth_um)
        if self.target_depth_um < 0:
            raise ValueError(f"removal.target_depth_um must be >= 0 um (0: the target force's "
                             f"depth on flat stock), got {self.target_depth_um!r}")
        if not 0.0 < self.lead_angle_deg <= 90.0:
            raise ValueError(f"removal.lead_angle_deg must be in (0, 90] degrees, got "
                             f"{self.lead_angle_deg!r}")
        if self.cell_size_m > 0.002:
            raise ValueError(f"removal.cell_size_m must be in (0, 0.002] m (a few cells across "
                             f"the patch), got {self.cell_size_m!r}")
        return self
