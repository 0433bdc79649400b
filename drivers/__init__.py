"""Backends behind the hal joint interface: ``sim_backend`` (Pinocchio plant) and ``can_motor`` (CiA-402)."""
