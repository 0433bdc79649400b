"""A record's header rebuilds the loop's sample layout (what replay and report rely on)."""

from __future__ import annotations

import pytest
from telemetry_samples import JOINTS

from exort.records.replay import layout_from_labels
from exort.telemetry.ring import loop_layout
from hal.errors import ConfigError


def test_layout_round_trips_through_the_header() -> None:
    original = loop_layout(JOINTS, {"sigma": 5, "weights": 3, "gain": 1})
    rebuilt = layout_from_labels(original.labels())
    assert rebuilt.joint_names == original.joint_names
    assert [(c.name, c.width, c.offset, c.per_joint) for c in rebuilt.channels.values()] == [
        (c.name, c.width, c.offset, c.per_joint) for c in original.channels.values()
    ]


def test_header_without_joints_or_with_a_missing_joint_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"no q\.<joint> columns"):
        layout_from_labels(["cycle", "t", "x[0]", "x[1]"])
    labels = loop_layout(JOINTS).labels()
    labels.remove("tau.elbow_flexion")
    with pytest.raises(ConfigError, match="'tau' does not have one column per joint"):
        layout_from_labels(labels)
