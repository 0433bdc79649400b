"""References for the controllers: analytic scenario references and Ruckig-smoothed therapy sessions."""

from exort.trajectory.reference import Reference, ReferenceSource

__all__ = ["Reference", "ReferenceSource"]
