"""Reading YAML configuration with errors that name the file and the key.

Every config loader in exort goes through ``read_yaml`` and ``Section`` so that a typo in a key, a wrong
type or a missing value is reported as one line: ``configs/x.yaml: exercises[2].joints: unknown key 'elbw'``.
Start-up only; never called from the control cycle.

``read_yaml`` has limits far above any real config, so that no file makes it hang, exhaust memory or
fail with anything but one such line: at most ``MAX_CONFIG_BYTES`` (checked before reading), UTF-8
without a byte-order mark (a UTF-16/32 mark, a NUL byte or invalid UTF-8 is refused, naming the line),
collections nested at most ``MAX_DEPTH`` deep, at most ``MAX_ALIASES`` aliases (``*name``), at most
``MAX_NODES`` values once aliases are expanded (a "billion laughs" document is small until a reader walks
it) and no alias inside the node it names. A value its tag cannot read (``!!int abc``) names its line.
"""

from __future__ import annotations

import codecs
import re
from pathlib import Path
from typing import Any

import yaml

from hal.errors import ConfigError

#: the largest config file read [bytes]: 90 times the largest shipped one (2.9 kB), and a bound on the time
#: PyYAML's pure-Python reader takes (~1 min for 1 MiB of flow list on a loaded 2-core machine)
MAX_CONFIG_BYTES = 256 * 1024
#: the deepest nesting of collections (the top-level mapping is 1); the shipped configs reach 5
MAX_DEPTH = 64
#: the most aliases (``*name``) in one file; the shipped configs use none
MAX_ALIASES = 100
#: the most values (scalars and collections) in one file with every alias expanded
MAX_NODES = 1_000_000
_BOMS = ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"), (codecs.BOM_UTF16_LE, "UTF-16"),
         (codecs.BOM_UTF16_BE, "UTF-16"))  # UTF-32 first: its little-endian mark begins with UTF-16's


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader with YAML 1.2 core-schema scalars and duplicate keys refused.

    YAML 1.1 (PyYAML's default) reads ``gear_ratio: 100:1`` as the base-60 integer 6001, ``yes``/``on`` as
    true and ``1e9`` as a string; here only ``true``/``false`` are booleans, integers are decimal, ``0x``
    or ``0o``, ``1e9`` is a float, and anything else (``100:1``) stays a string for the loaders to refuse.
    A key given twice in one mapping is an error (YAML 1.1 keeps the last one silently). The composer counts
    depth, aliases and expanded values against the module's limits.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0
        self._nodes = 0  # values composed so far, each alias counted as the values of the node it names
        self._sizes: dict[yaml.Node, int] = {}  # each completed node -> its values, aliases expanded

    def compose_node(self, parent: yaml.Node | None, index: int) -> yaml.Node | None:
        mark = self.peek_event().start_mark
        if self.check_event(yaml.AliasEvent):
            node = super().compose_node(parent, index)
            assert node is not None  # an alias to an unknown anchor is a ComposerError
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                raise yaml.composer.ComposerError(None, None, f"more than {MAX_ALIASES} aliases", mark)
            if node not in self._sizes:
                raise yaml.composer.ComposerError(None, None, "an alias inside the node it names", mark)
            self._count(self._sizes[node], mark)
            return node
        collection = self.check_event(yaml.MappingStartEvent, yaml.SequenceStartEvent)  # a scalar nests nothing
        self._depth += collection
        if self._depth > MAX_DEPTH:
            raise yaml.composer.ComposerError(None, None, f"collections nested deeper than {MAX_DEPTH} levels", mark)
        before = self._nodes
        node = super().compose_node(parent, index)
        self._depth -= collection
        self._count(1, mark)
        if node is not None:
            self._sizes[node] = self._nodes - before
        return node

    def _count(self, values: int, mark: yaml.Mark) -> None:
        self._nodes += values
        if self._nodes > MAX_NODES:
            raise yaml.composer.ComposerError(
                None, None, f"more than {MAX_NODES} values once its aliases are expanded", mark)

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep=deep)
        except (ValueError, TypeError, KeyError, IndexError, OverflowError) as exc:  # e.g. !!int abc
            value = node.value if isinstance(node, yaml.ScalarNode) else getattr(node, "id", "a node")
            raise yaml.constructor.ConstructorError(
                None, None, f"cannot read {str(value)[:40]!r} as {node.tag} ({exc})", node.start_mark) from None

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
        if not text:
            raise ValueError("empty")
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
    missing, too large or not UTF-8 file, bad YAML, a limit exceeded (module docstring) or a non-mapping is a
    ConfigError."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("no such file", file=str(p))
    text = _read_text(p)
    try:
        data = yaml.load(text, Loader=_Loader)  # a SafeLoader subclass
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow (a control character)
        line = text.count("\n", 0, exc.position) + 1
        raise ConfigError(f"line {line}: unacceptable character #x{exc.character:04x}", file=str(p)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "YAML"
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())  # one line
        raise ConfigError(f"{where}: {problem}", file=str(p)) from None
    if not isinstance(data, dict):
        raise ConfigError("expected a mapping at the top level", file=str(p))
    return data


def _read_text(p: Path) -> str:
    """The file as text: at most MAX_CONFIG_BYTES of UTF-8 without a byte-order mark and NUL bytes."""
    try:
        size = p.stat().st_size
        if size <= MAX_CONFIG_BYTES:
            with p.open("rb") as f:
                data = f.read(MAX_CONFIG_BYTES + 1)  # the file may have grown since
            size = len(data)
    except OSError as exc:
        raise ConfigError(f"cannot read it: {exc.strerror or exc}", file=str(p)) from None
    if size > MAX_CONFIG_BYTES:
        raise ConfigError(f"{size} bytes is larger than a config may be ({MAX_CONFIG_BYTES // 1024} KiB)", file=str(p))
    for bom, name in _BOMS:
        if data.startswith(bom):
            raise ConfigError(f"is {name} (a byte-order mark); save it as UTF-8", file=str(p))
    if data.startswith(codecs.BOM_UTF8):
        raise ConfigError("starts with a UTF-8 byte-order mark; save it as UTF-8 without one", file=str(p))
    nul = data.find(b"\0")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise ConfigError(f"line {line}: a NUL byte (a binary file, or UTF-16 without a "
                          "byte-order mark); a config is UTF-8 text", file=str(p))
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(f"line {line}: not UTF-8 (byte 0x{data[exc.start]:02x}); save it as UTF-8",
                          file=str(p)) from None
