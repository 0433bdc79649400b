"""Driver factories by name, imported lazily (like python-can's interface registry).

Each driver package registers its factory (``hal.factory.DriverFactory``) under a name, as a
``"package.module:function"`` string that is imported on first use, so that the simulator needs neither
python-can nor a CAN interface and a CAN run never compiles the simulator. The shipped packages register
themselves when ``drivers`` is imported (``"sim"``, ``"can_motor"``); a plug-in calls ``register_driver``.
Start-up only.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass

from hal.errors import DriverNotFoundError
from hal.factory import DriverFactory, DriverPlan


@dataclass(frozen=True, slots=True)
class DriverEntry:
    """One registered driver.

    Attributes:
        name: the name (``exort run --backend NAME``).
        target: its factory, or ``"package.module:function"`` naming it (imported on first use).
        default_deploy: the deploy config (a name in ``configs/deploy``) it runs when none is given; None:
            one must be given.
        deploy_hint: what to give when none is (for the error).
    """

    name: str
    target: str | DriverFactory
    default_deploy: str | None = None
    deploy_hint: str = ""


_FACTORIES: dict[str, DriverEntry] = {}


def register_driver(name: str, target: str | DriverFactory, *, default_deploy: str | None = None,
                    deploy_hint: str = "") -> None:
    """Register the factory ``target`` (a callable, or ``"package.module:function"``) under ``name``."""
    if isinstance(target, str) and ":" not in target:
        raise ValueError(f"driver target {target!r} must look like 'package.module:function'")
    _FACTORIES[name] = DriverEntry(name, target, default_deploy, deploy_hint)


def driver_names() -> list[str]:
    """The registered driver names, sorted."""
    return sorted(_FACTORIES)


def driver_entry(name: str) -> DriverEntry:
    """The registration of ``name``.

    Raises:
        DriverNotFoundError: the name is unknown (the message lists the known ones).
    """
    try:
        return _FACTORIES[name]
    except KeyError:
        raise DriverNotFoundError(
            f"unknown driver {name!r}; known drivers: {', '.join(driver_names())}"
        ) from None


def get_factory(name: str) -> DriverFactory:
    """Import and return the factory registered as ``name``.

    Raises:
        DriverNotFoundError: the name is unknown, or its module cannot be imported (the message names
            both the driver and the missing module), or the target is not callable.
    """
    target = driver_entry(name).target
    if not isinstance(target, str):
        return target
    module_name, _, attribute = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise DriverNotFoundError(
            f"driver {name!r} ({target}) cannot be imported: {exc}. "
            f"Is its dependency installed (pip install -e .)?"
        ) from exc
    factory = getattr(module, attribute, None)
    if not callable(factory) or (isinstance(factory, type) and not issubclass(factory, DriverPlan)):
        raise DriverNotFoundError(f"driver {name!r}: {target} is not a driver factory (a function of a "
                                  "DriverRequest)")
    return factory
