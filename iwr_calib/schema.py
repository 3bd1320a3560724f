"""Typed field specifications for the files users give (CAL.json, robot configs, target YAML).

A schema is a tree of specs: :class:`Number` (finite, bounds, unit), :class:`Integer`,
:class:`String` (choices), :class:`Bool`, :class:`Vector` (a list of numbers of a fixed length,
finite, optionally of unit norm), :class:`ListOf`, :class:`Record` (a mapping with required and
optional fields), :class:`Anything`.  :func:`check` walks a parsed document (JSON/YAML) and raises
one :class:`~iwr_calib.errors.ConfigError` (exit 2) naming the file and the field path::

    cal.json: parameters[3].value: expected a finite number (m), got 'oops'

Every spec takes ``nullable=True`` to accept ``null``.  Units are SI (m, rad): a ``unit`` is
shown in messages, and ``max_abs`` bounds a magnitude (a length above 50 m is a file written in
millimetres).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from iwr_calib.errors import ConfigError, UserError

__all__ = [
    "ANGLE",
    "LENGTH",
    "POSE",
    "Anything",
    "Bool",
    "Integer",
    "ListOf",
    "Number",
    "Record",
    "Spec",
    "String",
    "Vector",
    "check",
]


def _show(value: Any, limit: int = 40) -> str:
    """A short ``repr`` of an offending value (one line)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _where(path: str) -> str:
    return path or "(top level)"


@dataclass(frozen=True)
class Spec:
    """Base of all specs: ``nullable`` (keyword only) accepts ``None``."""

    nullable: bool = field(default=False, kw_only=True)

    def describe(self) -> str:  # pragma: no cover - overridden
        return "a value"

    def validate(self, value: Any, path: str, fail) -> None:  # pragma: no cover - overridden
        raise NotImplementedError

    def check_value(self, value: Any, path: str, fail) -> None:
        if value is None:
            if not self.nullable:
                fail(path, f"expected {self.describe()}, got null")
            return
        self.validate(value, path, fail)


def _is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


@dataclass(frozen=True)
class Number(Spec):
    """A real number, finite unless ``finite=False``, within ``[minimum, maximum]`` and ``|x| <= max_abs``."""

    finite: bool = True
    minimum: float | None = None
    maximum: float | None = None
    max_abs: float | None = None
    unit: str = ""

    def describe(self) -> str:
        what = "a finite number" if self.finite else "a number"
        return what + (f" ({self.unit})" if self.unit else "")

    def validate(self, value: Any, path: str, fail) -> None:
        if not _is_number(value) or (self.finite and not math.isfinite(value)):
            fail(path, f"expected {self.describe()}, got {_show(value)}")
        unit = f" {self.unit}" if self.unit else ""
        if self.minimum is not None and value < self.minimum:
            fail(path, f"{value:g}{unit} is below the minimum {self.minimum:g}{unit}")
        if self.maximum is not None and value > self.maximum:
            fail(path, f"{value:g}{unit} is above the maximum {self.maximum:g}{unit}")
        if self.max_abs is not None and abs(value) > self.max_abs:
            fail(path, f"{value:g}{unit} is not plausible (magnitude above {self.max_abs:g}{unit}); "
                       "files are SI (m, rad)")


@dataclass(frozen=True)
class Integer(Spec):
    """An integer (not a bool), at least ``minimum``."""

    minimum: int | None = None

    def describe(self) -> str:
        return "an integer"

    def validate(self, value: Any, path: str, fail) -> None:
        if isinstance(value, bool) or not isinstance(value, int):
            fail(path, f"expected an integer, got {_show(value)}")
        if self.minimum is not None and value < self.minimum:
            fail(path, f"{value} is below the minimum {self.minimum}")


@dataclass(frozen=True)
class String(Spec):
    """A string, one of ``choices`` when given."""

    choices: tuple[str, ...] | None = None

    def describe(self) -> str:
        return f"one of {', '.join(map(repr, self.choices))}" if self.choices else "a string"

    def validate(self, value: Any, path: str, fail) -> None:
        if not isinstance(value, str) or (self.choices is not None and value not in self.choices):
            fail(path, f"expected {self.describe()}, got {_show(value)}")


@dataclass(frozen=True)
class Bool(Spec):
    """``true`` or ``false``."""

    def describe(self) -> str:
        return "true or false"

    def validate(self, value: Any, path: str, fail) -> None:
        if not isinstance(value, bool):
            fail(path, f"expected true or false, got {_show(value)}")


@dataclass(frozen=True)
class Vector(Spec):
    """A list of ``length`` numbers (finite), each as ``item``; ``unit_norm`` within ``norm_tol``."""

    length: int = 3
    item: Number = field(default_factory=Number)
    unit_norm: bool = False
    norm_tol: float = 1e-6

    def describe(self) -> str:
        unit = f" ({self.item.unit})" if self.item.unit else ""
        return f"a list of {self.length} finite numbers{unit}"

    def validate(self, value: Any, path: str, fail) -> None:
        if not isinstance(value, (list, tuple)) or len(value) != self.length:
            fail(path, f"expected {self.describe()}, got {_show(value)}")
        for i, x in enumerate(value):
            self.item.check_value(x, f"{path}[{i}]", fail)
        if self.unit_norm:
            norm = math.sqrt(sum(x * x for x in value))
            if abs(norm - 1.0) > self.norm_tol:
                fail(path, f"norm {norm:.6g} is not 1 (a unit quaternion xyzw is expected)")


@dataclass(frozen=True)
class ListOf(Spec):
    """A list whose items all match ``item``, with at least ``min_length`` items."""

    item: Spec = field(default_factory=lambda: Anything())
    min_length: int = 0

    def describe(self) -> str:
        return "a list"

    def validate(self, value: Any, path: str, fail) -> None:
        if not isinstance(value, list):
            fail(path, f"expected a list, got {_show(value)}")
        if len(value) < self.min_length:
            fail(path, f"expected at least {self.min_length} items, got {len(value)}")
        for i, x in enumerate(value):
            self.item.check_value(x, f"{path}[{i}]", fail)


@dataclass(frozen=True)
class Record(Spec):
    """A mapping: ``required`` and ``optional`` fields by name; other keys are kept unless ``closed``."""

    required: Mapping[str, Spec] = field(default_factory=dict)
    optional: Mapping[str, Spec] = field(default_factory=dict)
    closed: bool = False

    def describe(self) -> str:
        return "a mapping"

    def validate(self, value: Any, path: str, fail) -> None:
        if not isinstance(value, dict):
            fail(path, f"expected a mapping, got {_show(value)}")
        prefix = f"{path}." if path else ""
        for name, spec in self.required.items():
            if name not in value:
                fail(path, f"the field '{name}' is missing")
            spec.check_value(value[name], prefix + name, fail)
        for name, spec in self.optional.items():
            if name in value:
                spec.check_value(value[name], prefix + name, fail)
        if self.closed:
            unknown = sorted(set(value) - set(self.required) - set(self.optional), key=str)
            if unknown:
                fail(path, f"unknown field {_show(unknown[0])}")


@dataclass(frozen=True)
class Anything(Spec):
    """Any value (``null`` too unless ``nullable=False``)."""

    nullable: bool = field(default=True, kw_only=True)

    def describe(self) -> str:
        return "a value"

    def validate(self, value: Any, path: str, fail) -> None:
        return None


#: A length in metres, plausible for a robot cell (|x| <= 50 m).
LENGTH = Number(unit="m", max_abs=50.0)
#: An angle in radians.
ANGLE = Number(unit="rad")
#: A pose: ``xyz`` (m) and ``quat`` (unit quaternion, scalar last).
POSE = Record(required={"xyz": Vector(3, LENGTH), "quat": Vector(4, Number(), unit_norm=True, norm_tol=1e-6)})


def check(spec: Spec, value: Any, source: str, *, error: type[UserError] = ConfigError,
          path: str = "") -> Any:
    """Check ``value`` (a parsed document, or a part of it at ``path``) against ``spec``.

    Returns ``value`` unchanged; raises ``error`` (a :class:`UserError`, exit 2) with the message
    ``"{source}: {field path}: {problem}"`` at the first violation, in document order.
    """

    def fail(where: str, problem: str) -> None:
        raise error(f"{source}: {_where(where)}: {problem}")

    spec.check_value(value, path, fail)
    return value


def check_each(items: Sequence[tuple[Spec, Any, str]], source: str) -> None:
    """:func:`check` several parts of one document: ``(spec, value, path)`` triples."""
    for spec, value, path in items:
        check(spec, value, source, path=path)
