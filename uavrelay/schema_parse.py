"""The validating reader behind scenario files: typed TOML values into frozen dataclasses, one error per key.

A table is a frozen dataclass whose fields carry their default and limits (:func:`checked`);
:func:`parse_table` reads one TOML table into it and raises :class:`ScenarioError` naming the file and
the key; :func:`to_data` turns a table back into TOML-compatible data.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from dataclasses import MISSING, dataclass, field
from typing import Any, TypeVar

T = TypeVar("T")


class ScenarioError(ValueError):
    """A scenario that cannot be used: one line naming the file, the dotted key and what was expected."""

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        text = f"{source}: {key}: {message}" if key else f"{source}: {message}"
        super().__init__(" ".join(text.split()))


@dataclass(frozen=True)
class Check:
    """Range and choice limits of a field; for tuples they apply to every element."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple[Any, ...] | None = None
    min_len: int = 0

    def describe(self, noun: str) -> str:
        """What a valid value looks like, e.g. 'a number > 0' or 'an integer in [1, 7]'."""
        if self.choices is not None:
            return "one of " + ", ".join(show(c) for c in self.choices)
        lo = (
            f"[{_num(self.ge)}"
            if self.ge is not None
            else f"({_num(self.gt)}"
            if self.gt is not None
            else None
        )
        hi = (
            f"{_num(self.le)}]"
            if self.le is not None
            else f"{_num(self.lt)})"
            if self.lt is not None
            else None
        )
        if lo and hi:
            return f"{noun} in {lo}, {hi}"
        if lo:
            return f"{noun} {'>=' if self.ge is not None else '>'} {lo[1:]}"
        if hi:
            return f"{noun} {'<=' if self.le is not None else '<'} {hi[:-1]}"
        return noun

    def accepts(self, value: Any) -> bool:
        """Whether a (type-checked) scalar value is within the limits."""
        if self.choices is not None:
            return value in self.choices
        return not (
            (self.gt is not None and not value > self.gt)
            or (self.ge is not None and not value >= self.ge)
            or (self.lt is not None and not value < self.lt)
            or (self.le is not None and not value <= self.le)
        )


NO_CHECK = Check()


def checked(
    default: Any = MISSING,
    *,
    factory: Any = MISSING,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[Any, ...] | None = None,
    min_len: int = 0,
) -> Any:
    """A dataclass field with its default (the one place defaults live) and its validation limits."""
    meta = {"check": Check(gt, ge, lt, le, choices, min_len)}
    if factory is not MISSING:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def internal(default: Any) -> Any:
    """A field set by the loader, not by the file (not an allowed key, not compared, not written back)."""
    return field(default=default, compare=False, metadata={"internal": True})


def _num(v: float | None) -> str:
    """A limit printed without a needless '.0'."""
    return str(int(v)) if v is not None and float(v).is_integer() else str(v)


def show(value: Any, limit: int = 60) -> str:
    """A short one-line rendering of a value found in a file."""
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, bool):
        return "true" if value else "false"
    text = (
        f'"{value}"' if isinstance(value, str) else _num(value) if isinstance(value, float) else repr(value)
    )
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _noun(tp: Any) -> str:
    """A type as the user sees it in a TOML file."""
    if tp is bool:
        return "true or false"
    if tp is int:
        return "an integer"
    if tp is float:
        return "a number"
    if tp is str:
        return "a string"
    return "a value"


_PLURAL = {float: "numbers", int: "integers", str: "strings", bool: "booleans"}


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _scalar(tp: Any, value: Any, key: str, source: str, check: Check) -> Any:
    """Type-check and range-check one scalar; ints are accepted where numbers are expected."""
    expected = check.describe(_noun(tp))
    if tp is float:
        ok = _is_number(value) and math.isfinite(value)
        result: Any = float(value) if ok else None
    elif tp is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        result = value
    else:
        ok = isinstance(value, tp)
        result = value
    if not ok or not check.accepts(result):
        raise ScenarioError(source, key, f"expected {expected}, got {show(value)}")
    return result


def _optional_inner(tp: Any) -> Any | None:
    """X for `X | None`, else None."""
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0]
    return None


def parse_value(tp: Any, value: Any, key: str, source: str, check: Check = NO_CHECK) -> Any:
    """Convert and validate one TOML value against a field type (scalar, tuple, table or array of tables)."""
    inner = _optional_inner(tp)
    if inner is not None:
        return parse_value(inner, value, key, source, check)
    if dataclasses.is_dataclass(tp):
        return parse_table(typing.cast(type, tp), value, key, source)
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        variadic = len(args) == 2 and args[1] is Ellipsis
        elem = args[0]
        if dataclasses.is_dataclass(elem):
            what = "an array of tables"
        else:
            what = f"a list of {'' if variadic else f'{len(args)} '}{_PLURAL.get(elem, 'values')}"
        if check.min_len and variadic:
            what += f" (at least {check.min_len})"
        if not isinstance(value, list) or (not variadic and len(value) != len(args)):
            raise ScenarioError(source, key, f"expected {what}, got {show(value)}")
        if len(value) < check.min_len:
            raise ScenarioError(source, key, f"expected {what}, got {len(value)}")
        return tuple(parse_value(elem, v, f"{key}[{i}]", source, check) for i, v in enumerate(value))
    return _scalar(tp, value, key, source, check)


def parse_table(cls: type[T], data: Any, key: str, source: str) -> T:
    """Build a frozen dataclass from a TOML table: unknown keys, missing keys and bad values are errors."""
    where = key or "(top level)"
    if not isinstance(data, dict):
        raise ScenarioError(source, where, f"expected a table, got {show(data)}")
    hints = typing.get_type_hints(cls)
    allowed = {f.name: f for f in dataclasses.fields(typing.cast(Any, cls)) if not f.metadata.get("internal")}
    for name in data:
        if name not in allowed:
            close = difflib.get_close_matches(name, list(allowed), n=1, cutoff=0.6)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ScenarioError(
                source,
                f"{key}.{name}" if key else name,
                f"unknown key{hint}; expected one of: {', '.join(allowed)}",
            )
    kwargs: dict[str, Any] = {}
    for name, f in allowed.items():
        sub = f"{key}.{name}" if key else name
        check = f.metadata.get("check", NO_CHECK)
        if name not in data:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ScenarioError(source, sub, f"missing key; expected {_expected(hints[name], check)}")
            continue
        kwargs[name] = parse_value(hints[name], data[name], sub, source, check)
    return cls(**kwargs)


def _expected(tp: Any, check: Check) -> str:
    """Short description of what a missing key should hold."""
    if dataclasses.is_dataclass(tp):
        return "a table"
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        if dataclasses.is_dataclass(args[0]):
            return "an array of tables"
        count = "" if args[-1] is Ellipsis else f"{len(args)} "
        return f"a list of {count}{_PLURAL.get(args[0], 'values')}"
    return check.describe(_noun(tp))


def to_data(obj: Any) -> Any:
    """A dataclass tree as TOML-compatible data (tuples as lists, None omitted, loader fields skipped)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {
            f.name: to_data(getattr(obj, f.name))
            for f in dataclasses.fields(obj)
            if not f.metadata.get("internal") and getattr(obj, f.name) is not None
        }
    if isinstance(obj, tuple):
        return [to_data(v) for v in obj]
    return obj
