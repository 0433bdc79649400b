"""Reading YAML configuration with errors that name the file and the key.

Every config loader in exort goes through ``read_yaml`` and ``Section`` so that a typo in a key, a wrong
type or a missing value is reported as one line: ``configs/x.yaml: exercises[2].joints: unknown key 'elbw'``.
Start-up only; never called from the control cycle.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from hal.errors import ConfigError


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 core-schema scalars and duplicate keys refused.

    YAML 1.1 (PyYAML's default) reads ``gear_ratio: 100:1`` as the base-60 integer 6001, ``yes``/``on`` as
    true and ``1e9`` as a string; here only ``true``/``false`` are booleans, integers are decimal, ``0x``
    or ``0o``, ``1e9`` is a float, and anything else (``100:1``) stays a string for the loaders to refuse.
    A key given twice in one mapping is an error (YAML 1.1 keeps the last one silently).
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        first: dict[Any, yaml.Node] = {}  # each key of this mapping -> the node that first gave it
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                seen = first.setdefault(key, key_node)
            except TypeError:  # an unhashable key: the base class reports it
                continue
            if seen is not key_node:  # by node, not by line: a flow mapping {a: 1, a: 2} is on one line
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (first given on line {seen.start_mark.line + 1})",
                    key_node.start_mark)
        return super().construct_mapping(node, deep=deep)

    def construct_core_int(self, node: yaml.ScalarNode) -> int:
        text = str(self.construct_scalar(node))
        sign, digits = (-1, text[1:]) if text[0] == "-" else (1, text.lstrip("+"))
        if digits[:2] in ("0x", "0o"):
            return sign * int(digits[2:], 16 if digits[1] == "x" else 8)
        return sign * int(digits, 10)


_CORE_TAGS = {"tag:yaml.org,2002:bool", "tag:yaml.org,2002:int", "tag:yaml.org,2002:float"}
_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in _CORE_TAGS]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:int", re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$"), list("-+0123456789"))
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
    list("-+.0123456789"))
_Loader.add_constructor("tag:yaml.org,2002:int", _Loader.construct_core_int)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """Parse a YAML mapping from ``path`` (YAML 1.2 core scalars, duplicate keys refused: ``_Loader``); a
    missing file, bad YAML or a non-mapping is a ConfigError."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("no such file", file=str(p))
    try:
        data = yaml.load(p.read_text(), Loader=_Loader)  # a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "YAML"
        raise ConfigError(f"{where}: {getattr(exc, 'problem', exc)}", file=str(p)) from None
    if not isinstance(data, dict):
        raise ConfigError("expected a mapping at the top level", file=str(p))
    return data
