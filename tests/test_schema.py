"""The typed YAML reader: every kind of annotation, and one problem line per mistake."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest

from wmr_mj.checks.schema import build, check_fields, to_plain


@dataclass(frozen=True)
class Inner:
    gain: float = 1.0
    count: int = 2

    def __post_init__(self) -> None:
        check_fields([("gain", self.gain > 0, f"got {self.gain} (expected > 0)")])


@dataclass(frozen=True)
class Outer:
    name: str
    mode: Literal["a", "b"] = "a"
    flag: bool = False
    pair: tuple[float, float] = (0.0, 1.0)
    many: tuple[int, ...] = ()
    maybe: float | None = None
    inner: Inner = field(default_factory=Inner)
    items: tuple[Inner, ...] = ()


def read(data):
    problems = []
    return build(Outer, data, "", problems), problems


def test_defaults_fill_in_and_ints_are_accepted_as_floats():
    value, problems = read({"name": "x", "pair": [1, 2], "inner": {"gain": 3}})
    assert problems == []
    assert value == Outer(name="x", pair=(1.0, 2.0), inner=Inner(gain=3.0))
    assert isinstance(value.pair[0], float)


def test_nested_lists_of_dataclasses():
    value, problems = read({"name": "x", "items": [{"gain": 2.0}, {"count": 5}]})
    assert problems == []
    assert value.items == (Inner(gain=2.0), Inner(count=5))
    assert to_plain(value)["items"] == [{"gain": 2.0, "count": 2}, {"gain": 1.0, "count": 5}]


@pytest.mark.parametrize(
    "data, path, words",
    [
        ({}, "name", "missing"),
        ({"name": "x", "colour": 1}, "colour", "unknown key"),
        ({"name": "x", "mode": "c"}, "mode", "one of 'a', 'b'"),
        ({"name": "x", "flag": "yes"}, "flag", "true or false"),
        ({"name": "x", "pair": [1]}, "pair", "list of 2"),
        ({"name": "x", "pair": [1, "z"]}, "pair[1]", "a number"),
        ({"name": "x", "many": [1, 2.5]}, "many[1]", "whole number"),
        ({"name": "x", "maybe": "z"}, "maybe", "a number or null"),
        ({"name": "x", "inner": {"gain": -1}}, "inner.gain", "expected > 0"),
        ({"name": "x", "inner": 3}, "inner", "expected a mapping"),
        ({"name": "x", "inner": {"count": True}}, "inner.count", "whole number"),
        ({"name": "x", "items": [{"gain": 1}, {"bogus": 1}]}, "items[1].bogus", "unknown key"),
        ({"name": "x", "inner": {"gain": float("nan")}}, "inner.gain", "a number"),
    ],
)
def test_each_mistake_is_one_line_naming_the_field(data, path, words):
    value, problems = read(data)
    assert value is None
    assert len(problems) == 1, problems
    assert problems[0][0] == path
    assert words in problems[0][1]


def test_several_mistakes_give_several_lines():
    _, problems = read({"name": 3, "mode": "z", "extra": 1})
    assert sorted(p[0] for p in problems) == ["extra", "mode", "name"]
