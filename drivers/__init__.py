"""Backends behind the hal joint interface: ``sim_backend`` (Pinocchio plant) and ``can_motor`` (CiA-402).

Importing ``drivers`` imports each of its packages, and each registers its factory with ``hal.registry``
(lazily: a package's ``__init__`` imports neither its dependencies nor its driver), so a new driver is a
new package here and needs no edit anywhere else. ``ft_cuff`` is a module, not a driver: an F/T cuff sensor's
processing (tare, low-pass, τ = Jᵀ W), for any driver with a wrench reading.
"""

import importlib
import pkgutil

for _package in pkgutil.iter_modules(__path__):
    if _package.ispkg:
        importlib.import_module(f"{__name__}.{_package.name}")
