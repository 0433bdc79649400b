"""The YAML reader and ``Section``: YAML 1.2 core scalars, duplicate keys, element-wise number checks,
integers never truncated, and shipped-name fallback only for bare names."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from exort.config import MAX_ALIASES, MAX_CONFIG_BYTES, MAX_DEPTH, MAX_NODES, read_yaml
from exort.paths import CONFIG_DIR, resolve
from hal.config_section import Section
from hal.errors import ConfigError

#: characters that make YAML structure, for a text strategy that reaches the parser's corners
YAMLISH = " \n\t-:?,[]{}&*!|>'\"#%@`~.0123456789abexnulTF+_\\\u00e9\u2028\ufeff\x85\x01"


def load(tmp_path: Path, text: str) -> Section:
    f = tmp_path / "x.yaml"
    f.write_text(text)
    return Section(read_yaml(f), str(f))


def test_yaml_1_1_surprises_are_gone(tmp_path: Path) -> None:
    """PyYAML's YAML 1.1 reads 100:1 as 6001, yes as true and 1e9 as a string."""
    sec = load(tmp_path, "ratio: 100:1\nflag: yes\nbig: 1e9\nhex: 0x181\nleading: 010\non: true\n")
    assert sec.data == {"ratio": "100:1", "flag": "yes", "big": 1e9, "hex": 0x181, "leading": 10, "on": True}
    with pytest.raises(ConfigError, match=r"x\.yaml: ratio: expected a number, got str '100:1'"):
        sec.number("ratio")


def test_a_duplicate_key_is_refused_with_both_lines(tmp_path: Path) -> None:
    text = "name: s\nexercises:\n  - repetitions: 3\n    kind: cyclic\n    repetitions: 5\n"
    with pytest.raises(ConfigError, match=r"x\.yaml: line 5: duplicate key 'repetitions' \(first given on line 3\)"):
        load(tmp_path, text)


def test_vector_names_the_element_at_fault(tmp_path: Path) -> None:
    sec = load(tmp_path, "p:\n  k1: [1.0, 2, big, 4, 5]\n  k2: [1, null, 3, 4, 5]\n  k3: [1, 2, .nan, 4, 5]\n"
                         "  k4: [1, 2, 3]\n  k5: [1, true, 3, 4, 5]\n  k6: 2.5\n  k7: .inf\n").section("p")
    cases = {"k1": r"p\.k1\[2\]: expected a number, got str 'big'", "k2": r"p\.k2\[1\]: expected a number, got null",
             "k3": r"p\.k3\[2\]: value nan is not finite", "k4": r"p\.k4: expected 5 numbers \(or one for all\), got 3",
             "k5": r"p\.k5\[1\]: expected a number, got bool True",
             "k7": r"p\.k7: value inf is not finite"}  # one number: named without an index
    for key, message in cases.items():
        with pytest.raises(ConfigError, match=message):
            sec.vector(key, 5)
    assert sec.vector("k6", 5).tolist() == [2.5] * 5  # one number is broadcast


def test_integer_refuses_fractions_and_number_refuses_nan(tmp_path: Path) -> None:
    sec = load(tmp_path, "a: 2.5\nb: 7\nc: .nan\n")
    with pytest.raises(ConfigError, match=r"a: expected an integer, got float 2\.5"):
        sec.integer("a", lo=1, hi=10)
    assert sec.integer("b", lo=1, hi=10) == 7
    with pytest.raises(ConfigError, match=r"b: value 7 is outside \[1, 5\]"):
        sec.integer("b", lo=1, hi=5)
    with pytest.raises(ConfigError, match=r"c: value nan is not finite"):
        sec.number("c")


def test_a_missing_path_never_falls_back_to_a_shipped_file(tmp_path: Path) -> None:
    shipped = CONFIG_DIR / "sessions" / "elbow_forearm.yaml"
    assert resolve("elbow_forearm", "sessions") == shipped  # a bare name finds the shipped config
    assert resolve("elbow_forearm.yaml", "sessions") == shipped
    missing = tmp_path / "nope" / "elbow_forearm.yaml"
    assert resolve(missing, "sessions") == missing  # a path is taken as given, even when it does not exist


def test_a_missing_key_is_not_blamed_on_a_key_already_read(tmp_path: Path) -> None:
    """'start' is a key in its own right once read: it is no typo of a missing 'targets'; 'targts' is."""
    sec = load(tmp_path, "start: 1\n")
    sec.take("start", int)
    with pytest.raises(ConfigError, match=r"targets: missing required key$"):
        sec.take("targets", list)
    with pytest.raises(ConfigError, match=r"targets: missing required key \(is 'targts' a typo of it\?\)$"):
        load(tmp_path, "start: 1\ntargts: []\n").take("targets", list)


@pytest.mark.parametrize(("text", "key", "line", "first"), [
    ("posture: {elbow_flexion: 90, elbow_flexion: 100}\n", "elbow_flexion", 1, 1),  # both on one line
    ("p:\n  - {a: 1, b: 2,\n     a: 3}\n", "a", 3, 2),  # a flow mapping over two lines
    ("p: [{a: 1}, {a: 2, a: 3}]\n", "a", 1, 1),
])
def test_a_duplicate_key_in_a_flow_mapping_is_refused(tmp_path: Path, text: str, key: str, line: int,
                                                       first: int) -> None:
    """Sessions write postures as flow mappings; a joint given twice there must not silently keep the last."""
    message = rf"x\.yaml: line {line}: duplicate key '{key}' \(first given on line {first}\)"
    with pytest.raises(ConfigError, match=message):
        load(tmp_path, text)


def test_the_same_key_in_different_mappings_on_one_line_is_no_duplicate(tmp_path: Path) -> None:
    sec = load(tmp_path, "p: [{a: 1}, {a: 2}]\nq: {a: {a: 1}}\n")
    assert sec.data == {"p": [{"a": 1}, {"a": 2}], "q": {"a": {"a": 1}}}


@pytest.mark.parametrize("given", ["./elbow_forearm.yaml", "./elbow_forearm", "sessions/../elbow_forearm.yaml"])
def test_an_explicit_relative_path_never_falls_back_to_a_shipped_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, given: str
) -> None:
    """pathlib drops a leading './', but the user wrote a path, not a name: a missing file stays missing."""
    monkeypatch.chdir(tmp_path)  # no such file here
    assert resolve(given, "sessions") == Path(given)
    (tmp_path / "elbow_forearm.yaml").write_text("name: mine\n")
    (tmp_path / "sessions").mkdir()
    assert resolve("./elbow_forearm.yaml", "sessions") == Path("elbow_forearm.yaml")  # an existing one is taken


# ---- limits: size, encoding, nesting, aliases --------------------------------------------------------------
def read_bytes(tmp_path: Path, data: bytes) -> dict[str, object]:
    f = tmp_path / "x.yaml"
    f.write_bytes(data)
    return read_yaml(f)


def refusal(tmp_path: Path, data: bytes) -> str:
    """The one-line ConfigError ``read_yaml`` gives for ``data`` (which must be refused)."""
    with pytest.raises(ConfigError) as info:
        read_bytes(tmp_path, data)
    message = str(info.value)
    assert message.startswith(f"{tmp_path / 'x.yaml'}: ") and "\n" not in message, message
    return message


def test_a_file_over_the_size_limit_is_refused_unread(tmp_path: Path) -> None:
    f = tmp_path / "x.yaml"
    with f.open("wb") as out:
        out.truncate(50 * 1024 * 1024)  # 50 MB (sparse): refused by its size, never parsed
    with pytest.raises(ConfigError, match=r"x\.yaml: 52428800 bytes is larger than a config may be \(256 KiB\)$"):
        read_yaml(f)
    padded = b"a: 1\n" + b"#" * (MAX_CONFIG_BYTES - 6) + b"\n"
    assert len(padded) == MAX_CONFIG_BYTES and read_bytes(tmp_path, padded) == {"a": 1}  # the limit itself is read
    assert "larger than a config may be" in refusal(tmp_path, padded + b"\n")


@pytest.mark.parametrize(("data", "reason"), [
    ("a: 1\n".encode("utf-16"), r"is UTF-16 \(a byte-order mark\); save it as UTF-8"),
    ("a: 1\n".encode("utf-16-be"), r"line 1: a NUL byte"),
    ("a: 1\n".encode("utf-32"), r"is UTF-32 \(a byte-order mark\); save it as UTF-8"),
    ("\ufeffa: 1\n".encode(), r"starts with a UTF-8 byte-order mark; save it as UTF-8 without one"),
    (b"a: 1\nb: caf\xe9\n", r"line 2: not UTF-8 \(byte 0xe9\)"),
    (b"\x7fELF\x02\x01\x01\x00\x00\x00", r"line 1: a NUL byte \(a binary file"),
    (b"a: 1\nb: \x01\n", r"line 2: unacceptable character #x0001"),
])
def test_any_encoding_but_utf_8_is_refused(tmp_path: Path, data: bytes, reason: str) -> None:
    assert re.search(reason, refusal(tmp_path, data))


def test_utf_8_beyond_ascii_is_read(tmp_path: Path) -> None:
    assert read_bytes(tmp_path, "name: Übung für den Ellbogen — 90°\n".encode()) == {
        "name": "Übung für den Ellbogen — 90°"}


def nested(depth: int, flow: bool, mapping: bool) -> bytes:
    """A document whose innermost value is ``depth`` collections deep (the top-level mapping is 1)."""
    if flow:
        open_, close = ("{k: ", "}") if mapping else ("[", "]")
        return ("top: " + open_ * (depth - 1) + "1" + close * (depth - 1) + "\n").encode()
    lines = [("  " * i) + ("k:" if mapping else "-") for i in range(depth - 1)]
    text = "top:\n" + "\n".join("  " + line for line in lines) + "\n" + "  " * depth + "1\n"
    return text.encode() if depth > 1 else b"top: 1\n"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(depth=st.integers(1, 3 * MAX_DEPTH) | st.integers(3 * MAX_DEPTH, 20_000),
       flow=st.booleans(), mapping=st.booleans())
@example(depth=MAX_DEPTH, flow=False, mapping=False)  # the limit itself, and one past it, in every run
@example(depth=MAX_DEPTH, flow=True, mapping=True)
@example(depth=MAX_DEPTH + 1, flow=False, mapping=True)
@example(depth=MAX_DEPTH + 1, flow=True, mapping=False)
def test_nesting_is_read_up_to_the_limit_and_refused_beyond(tmp_path: Path, depth: int, flow: bool,
                                                           mapping: bool) -> None:
    depth = depth if flow else min(depth, 400)  # block indentation grows as depth**2: 400 is 160 kB
    data = nested(depth, flow, mapping)
    if depth <= MAX_DEPTH:
        value: object = read_bytes(tmp_path, data)["top"]
        for _ in range(depth - 1):
            value = value["k"] if mapping else value[0]  # type: ignore[index]
        assert value == 1
    else:
        assert f"nested deeper than {MAX_DEPTH} levels" in refusal(tmp_path, data)


def test_an_alias_bomb_is_refused(tmp_path: Path) -> None:
    """Billion laughs: 9 levels of 9 aliases each, 387 MB once expanded, from 600 bytes."""
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 9) + "]")
    assert f"line 7: more than {MAX_NODES} values once its aliases are expanded" in refusal(
        tmp_path, "\n".join(lines).encode())


def test_aliases_beyond_the_count_are_refused(tmp_path: Path) -> None:
    many = ", ".join(["*a"] * MAX_ALIASES)
    assert read_bytes(tmp_path, f"a: &a 1\nb: [{many}]\n".encode())["b"] == [1] * MAX_ALIASES
    assert f"line 2: more than {MAX_ALIASES} aliases" in refusal(tmp_path, f"a: &a 1\nb: [{many}, *a]\n".encode())


def test_few_aliases_that_expand_too_far_are_refused(tmp_path: Path) -> None:
    """Doubling 30 times takes 60 aliases (within the count) and would expand to 2**30 values."""
    lines = ["l0: &l0 [x, x]"] + [f"l{i}: &l{i} [*l{i - 1}, *l{i - 1}]" for i in range(1, 31)]
    assert MAX_ALIASES >= 60
    message = refusal(tmp_path, "\n".join(lines).encode())
    assert f"more than {MAX_NODES} values once its aliases are expanded" in message


def test_a_recursive_alias_is_refused(tmp_path: Path) -> None:
    assert "an alias inside the node it names" in refusal(tmp_path, b"a: &a [1, *a]\n")


def test_an_anchor_used_a_few_times_is_read(tmp_path: Path) -> None:
    data = b"gains: &g {kp: 1, kd: 2}\nelbow: *g\nwrist: *g\n"
    assert read_bytes(tmp_path, data) == {"gains": {"kp": 1, "kd": 2}, "elbow": {"kp": 1, "kd": 2},
                                          "wrist": {"kp": 1, "kd": 2}}


@pytest.mark.parametrize(("data", "reason"), [
    (b"a: !!int abc\n", r"line 1: cannot read 'abc' as tag:yaml.org,2002:int"),
    (b"a: !!int ''\n", r"line 1: cannot read '' as tag:yaml.org,2002:int"),
    (b"a: !!float x\n", r"line 1: cannot read 'x' as tag:yaml.org,2002:float"),
    (b"a: !!bool maybe\n", r"line 1: cannot read 'maybe' as tag:yaml.org,2002:bool"),
    (b"\n\na: " + b"9" * 5000 + b"\n", r"line 3: cannot read '9999"),
])
def test_a_value_its_tag_cannot_read_is_a_config_error(tmp_path: Path, data: bytes, reason: str) -> None:
    assert re.search(reason, refusal(tmp_path, data))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=400) | st.text(alphabet=YAMLISH, max_size=200).map(str.encode))
def test_any_bytes_give_a_mapping_or_one_config_error_line(tmp_path: Path, data: bytes) -> None:
    try:
        assert isinstance(read_bytes(tmp_path, data), dict)
    except ConfigError as exc:
        assert str(exc).startswith(str(tmp_path / "x.yaml")) and "\n" not in str(exc), str(exc)
