"""Input strictness shared by every config model: numbers are numbers, and values quoted in
error messages are bounded.

:class:`NumbersNotBooleans` is the base of the core's config tables, the study tables and
every plugin's :class:`~sphkit.api.plugins.Options`: a field declared as a number (``float``,
``int``, or a tuple, list or optional of them) refuses ``true`` / ``false``, which pydantic's
lax mode would otherwise take as 1 / 0 (``end_time = true`` was read as 1 s). A field that
admits a boolean and a number (``bool | float``) is left alone. A field declared ``bool``
takes only ``true`` / ``false`` (pydantic's lax mode took "yes", "off", 1 and 0).

:func:`bounded_repr` quotes a value in an error message without walking more than a fixed
number of its items, so a value built from a YAML alias bomb (a billion laughs) is quoted in
microseconds instead of hanging the formatter.
"""

from __future__ import annotations

import types
import typing
from functools import cache
from typing import Any

from pydantic import BaseModel, ConfigDict, model_validator

REPR_CHARS = 200
"""Longest quotation of a value in an error message, characters."""


def _numeric_only(annotation: Any) -> bool:
    """Whether an annotation admits int or float somewhere and never bool."""
    found = {"number": False, "bool": False}

    def walk(tp: Any, depth: int = 0) -> None:
        if depth > 8:
            return
        if tp is bool:
            found["bool"] = True
        elif tp in (int, float):
            found["number"] = True
        elif tp is Any or tp is object:
            found["bool"] = True  # anything goes
        origin = typing.get_origin(tp)
        if origin is typing.Annotated:
            walk(typing.get_args(tp)[0], depth + 1)
            return
        if origin is typing.Literal:
            if any(isinstance(a, bool) for a in typing.get_args(tp)):
                found["bool"] = True
            return
        if origin in (typing.Union, types.UnionType, tuple, list, set, frozenset):
            for arg in typing.get_args(tp):
                if arg is not Ellipsis:
                    walk(arg, depth + 1)

    walk(annotation)
    return found["number"] and not found["bool"]


@cache
def flag_fields(model: type[BaseModel]) -> frozenset[str]:
    """Names of the fields of ``model`` declared ``bool`` or ``bool | None``."""
    none = type(None)
    return frozenset(name for name, f in model.model_fields.items()
                     if f.annotation is bool or (typing.get_origin(f.annotation) in (
                         typing.Union, types.UnionType)
                         and set(typing.get_args(f.annotation)) == {bool, none}))


@cache
def number_fields(model: type[BaseModel]) -> frozenset[str]:
    """Names of the fields of ``model`` declared as numbers only (no bool, no Any)."""
    return frozenset(name for name, f in model.model_fields.items()
                     if _numeric_only(f.annotation))


class Refused:
    """Stands in for a value the strictness rules refuse (a boolean given to a number
    field, anything but a boolean given to a boolean field): no type accepts it, so
    pydantic reports the field's own dotted path, and the error formatter writes ``why``.
    Its repr is the value as a file writes it."""

    __slots__ = ("value", "why")

    def __init__(self, value: Any, why: str) -> None:
        self.value = value
        self.why = why

    def __repr__(self) -> str:
        if isinstance(self.value, bool):
            return "true" if self.value else "false"
        return bounded_repr(self.value)


NOT_A_BOOLEAN = "must be a number, not a boolean (true/false)"
NOT_TRUE_OR_FALSE = "must be true or false"


def _mark_number(value: Any) -> Any:
    if isinstance(value, bool):
        return Refused(value, NOT_A_BOOLEAN)
    if isinstance(value, list | tuple) and any(isinstance(v, bool) for v in value):
        return [Refused(v, NOT_A_BOOLEAN) if isinstance(v, bool) else v for v in value]
    return value


def _mark_flag(value: Any) -> Any:
    if value is None or isinstance(value, bool):
        return value
    return Refused(value, NOT_TRUE_OR_FALSE)


class NumbersNotBooleans(BaseModel):
    """A pydantic model whose number fields refuse booleans and whose boolean fields refuse
    anything else, "yes" and 1 included (see the module docstring).

    Validators are built on a model's first use, not when its class is defined
    (``defer_build``): discovery defines every installed plugin's options model and a run
    uses a few, and ``import sphkit.api`` builds none."""

    model_config = ConfigDict(defer_build=True)

    @model_validator(mode="before")
    @classmethod
    def _no_booleans_for_numbers(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        numeric, flags = number_fields(cls), flag_fields(cls)
        if not numeric and not flags:
            return data
        keys = {(f.alias or name): name for name, f in cls.model_fields.items()}
        out = None
        for key, value in data.items():
            field = keys.get(key, key)
            mark = _mark_number if field in numeric else _mark_flag if field in flags else None
            if mark is not None:
                marked = mark(value)
                if marked is not value:
                    out = dict(data) if out is None else out
                    out[key] = marked
        return data if out is None else out


def bounded_repr(value: Any, limit: int = REPR_CHARS) -> str:
    """``repr(value)`` cut to about ``limit`` characters, visiting at most a few hundred
    items of nested lists, tuples and dicts (shared sub-objects are not expanded twice
    over: the walk stops when the budget is spent)."""
    budget = [limit]
    out = _brepr(value, budget, 0)
    return out if len(out) <= limit else out[: limit - 3] + "..."


def _brepr(value: Any, budget: list[int], depth: int) -> str:
    if budget[0] <= 0:
        return "..."
    if isinstance(value, dict | list | tuple):
        budget[0] -= 2  # the brackets: even empty containers spend the budget
    if isinstance(value, dict):
        if depth > 6:
            return "{...}"
        parts = []
        for k, v in value.items():
            if budget[0] <= 0:
                parts.append("...")
                break
            parts.append(f"{_brepr(k, budget, depth + 1)}: {_brepr(v, budget, depth + 1)}")
        return "{" + ", ".join(parts) + "}"
    if isinstance(value, list | tuple):
        if depth > 6:
            return "[...]"
        parts = []
        for v in value:
            if budget[0] <= 0:
                parts.append("...")
                break
            parts.append(_brepr(v, budget, depth + 1))
        text = ", ".join(parts)
        return f"[{text}]" if isinstance(value, list) else f"({text})"
    if isinstance(value, str) and len(value) > budget[0]:
        text = repr(value[: max(budget[0], 8)]) + "..."
    elif isinstance(value, bytes | bytearray) and len(value) > budget[0]:
        text = repr(bytes(value[: max(budget[0], 8)])) + "..."
    else:
        text = repr(value)
        if len(text) > 4 * budget[0] + 64:  # an object with a huge repr
            text = text[: budget[0]] + "..."
    budget[0] -= len(text)
    return text


__all__ = ["NOT_A_BOOLEAN", "NOT_TRUE_OR_FALSE", "NumbersNotBooleans", "REPR_CHARS", "Refused",
           "bounded_repr", "flag_fields", "number_fields"]
