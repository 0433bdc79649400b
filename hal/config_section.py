"""``Section``: a view of one mapping of a configuration file whose errors name the file and the key.

Every config loader (exort's, and the drivers' deploy configs) reads its mapping through ``Section``, so
that a typo in a key, a wrong type or a missing value is one line:
``configs/x.yaml: exercises[2].joints: unknown key 'elbw'``. Parsing the file is the caller's
(``exort.config.read_yaml``): this module needs no YAML library, so hal, safety and the drivers can use it.
Start-up only; never called from the control cycle.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping, Sequence
from typing import Any, TypeVar

import numpy as np

from hal.errors import ConfigError

T = TypeVar("T")

_MISSING: Any = object()


class Section:
    """A view of one mapping in a config file that remembers where it came from.

    ``take`` pulls a typed value and records the key; ``done()`` refuses any key nobody took, so a typo
    is never silently ignored.
    """

    def __init__(self, data: Mapping[str, Any], file: str, path: str = "") -> None:
        if not isinstance(data, Mapping):
            raise ConfigError(f"expected a mapping, got {type(data).__name__}", file=file, key=path or None)
        self.data = data
        self.file = file
        self.path = path
        self._taken: set[str] = set()

    def key(self, name: str) -> str:
        """The dotted path of ``name`` within the file."""
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, message: str) -> ConfigError:
        """A ConfigError about key ``name`` of this section."""
        return ConfigError(message, file=self.file, key=self.key(name))

    def has(self, name: str) -> bool:
        return name in self.data

    def take(self, name: str, kind: type[T] | tuple[type, ...], default: Any = _MISSING) -> Any:
        """The value of ``name``, checked to be of ``kind`` (int is accepted where float is asked)."""
        self._taken.add(name)
        if name not in self.data:
            if default is _MISSING:  # a key nobody has taken yet may be its typo (a taken one is another key)
                close = difflib.get_close_matches(name, [str(k) for k in self.data if k not in self._taken], n=1)
                hint = f" (is {close[0]!r} a typo of it?)" if close else ""
                raise self.error(name, f"missing required key{hint}")
            return default
        value = self.data[name]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if bool not in kinds and isinstance(value, bool) and (int in kinds or float in kinds):
            raise self.error(name, f"expected {_names(kinds)}, got a boolean")
        if not isinstance(value, kinds):
            raise self.error(name, f"expected {_names(kinds)}, got {type(value).__name__} {value!r}")
        return value

    def number(self, name: str, default: Any = _MISSING, *, lo: float = -np.inf, hi: float = np.inf) -> Any:
        """A float in [lo, hi] (or the default, which may be None, when the key is absent)."""
        v = self.take(name, float, default)
        if v is None:
            return None
        if not np.isfinite(v):
            raise self.error(name, f"value {v} is not finite")
        if not (lo <= v <= hi):
            raise self.error(name, f"value {v} is outside [{lo}, {hi}]")
        return float(v)

    def integer(self, name: str, default: Any = _MISSING, *, lo: int, hi: int) -> int:
        """An integer in [lo, hi]; a fraction (``2.5``) is refused, never truncated."""
        v = self.take(name, int, default)
        if not (lo <= v <= hi):
            raise self.error(name, f"value {v} is outside [{lo}, {hi}]")
        return int(v)

    def vector(self, name: str, n: int, default: Any = _MISSING, *, broadcast: bool = True) -> Any:
        """A float vector of length n; a scalar is broadcast to all n entries (unless ``broadcast`` is
        False: a pair such as [lower, upper]). An absent key gives the default as an array, or None when
        the default is None."""
        v = self.take(name, (list, float) if broadcast else list, default)
        if v is default and default is not _MISSING:
            return None if v is None else np.asarray(v, dtype=float)
        if isinstance(v, float):
            if not np.isfinite(v):  # named as the file gives it: one number, no index
                raise self.error(name, f"value {v} is not finite")
            v = [v] * n
        elif len(v) != n:
            raise self.error(name, f"expected {n} numbers{' (or one for all)' if broadcast else ''}, got {len(v)}")
        return np.asarray(self.numbers(name, v), dtype=float)

    def numbers(self, name: str, values: list[Any]) -> list[float]:
        """The list ``values`` of key ``name`` as floats, each a finite number (not a boolean); the first
        that is not is named by its index (``k1[4]``)."""
        for i, x in enumerate(values):
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                got = "null" if x is None else f"{type(x).__name__} {x!r}"
                raise self.error(f"{name}[{i}]", f"expected a number, got {got}")
            if not np.isfinite(x):
                raise self.error(f"{name}[{i}]", f"value {x} is not finite")
        return [float(x) for x in values]

    def require(self, name: str, values: Any, bound: float, *, strict: bool = False,
                joints: Sequence[str] | None = None, what: str = "") -> None:
        """Refuse the first entry of ``values`` (read from key ``name``) below ``bound`` (at it too when
        ``strict``), naming the entry (``k1[3]`` when the file gives a list), its joint, the value and the
        bound; ``what`` adds context (``exercise 'Elbow'``)."""
        arr = np.atleast_1d(np.asarray(values, dtype=float))
        bad = np.flatnonzero(arr <= bound if strict else arr < bound)
        if not bad.size:
            return
        j = int(bad[0])
        listed = isinstance(self.data.get(name), list)
        joint = f" (joint {joints[j]})" if listed and joints is not None else ""
        prefix = f"{what}: " if what else ""
        raise self.error(f"{name}[{j}]" if listed else name,
                         f"{prefix}value {arr[j]:g}{joint} must be {'>' if strict else '>='} {bound:g}")

    def section(self, name: str, default: Any = _MISSING) -> Section:
        """A nested mapping as its own Section."""
        v = self.take(name, dict, default)
        return Section(v if v is not None else {}, self.file, self.key(name))

    def sections(self, name: str) -> list[Section]:
        """A list of mappings, each as a Section (``name[i]``)."""
        items = self.take(name, list)
        return [Section(item, self.file, f"{self.key(name)}[{i}]") for i, item in enumerate(items)]

    def choice(self, name: str, options: Iterable[str], default: Any = _MISSING) -> str:
        """A string among ``options``."""
        opts = list(options)
        v = self.take(name, str, default)
        if v not in opts:
            raise self.error(name, f"{v!r} is not one of {', '.join(opts)}")
        return str(v)

    def done(self) -> None:
        """Refuse any key that was not taken (typos, stale keys)."""
        unknown = [k for k in self.data if k not in self._taken]
        if unknown:
            k = str(unknown[0])
            taken = sorted(str(t) for t in self._taken)
            close = difflib.get_close_matches(k, taken, n=1) or [t for t in taken if k in t]  # elbow: elbow_flexion
            hint = f" (did you mean {close[0]!r}?)" if len(close) == 1 else ""
            raise self.error(str(k), f"unknown key{hint}")


def _names(kinds: tuple[type, ...]) -> str:
    return " or ".join({float: "a number", int: "an integer", str: "a string", list: "a list",
                        dict: "a mapping", bool: "true/false"}.get(k, k.__name__) for k in kinds)
