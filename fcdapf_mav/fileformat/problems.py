"""A pydantic ``ValidationError`` as the project's one error sentence: key path, value, expected.

Pydantic reports where validation failed as a ``loc`` tuple that also holds the tags of
discriminated unions (``('obstacles', 'static', 0, 'circle', 'radius_cells')``) and says what it
wanted in its own words ("Input should be greater than 0"). A file's user wants the key path as it
is written in the file (``obstacles.static[0].radius_cells``) and the expectation in the terms of
the format ("a number > 0 (cells)"). :func:`first_problem` walks the model's annotations along the
``loc`` to drop the tags and find the field, then says what the field accepts from its own
constraints (bounds, lengths, choices, description): the text comes from the model, so it cannot
disagree with what was checked.
"""

from __future__ import annotations

import math
import reprlib
import types
import typing
from dataclasses import dataclass
from typing import Annotated, Any, Literal, get_args, get_origin

import annotated_types as at
from pydantic import AllowInfNan, BaseModel, Discriminator, Tag, ValidationError
from pydantic.fields import FieldInfo

MISSING = "<missing>"
"""The value shown for a required key that is absent."""


class FormatError(ValueError):
    """A file breaks its format: ``key_path`` (as written in the file), ``value``, ``expected``.

    The loaders turn it into their own typed error (``ScenarioError``, ``MissionError``) with the
    file name in front.
    """

    def __init__(self, key_path: str, value: Any, expected: str) -> None:
        self.key_path = key_path
        self.value = value
        self.expected = expected
        super().__init__(f"{key_path} = {reprlib.repr(value)}: expected {expected}")


def join(prefix: str, key: str | int) -> str:
    """``join("vehicles", 1)`` is ``vehicles[1]``, ``join("map", "m_per_cell")``
    ``map.m_per_cell``."""
    if isinstance(key, int) and not isinstance(key, bool):
        return f"{prefix}[{key}]"
    return f"{prefix}.{key}" if prefix else str(key)


@dataclass
class _Spot:
    """Where a ``loc`` points in the model: the key path and the annotation found there."""

    path: str
    annotation: Any
    parent: Any = None
    """The annotation of the mapping or list that holds the key (for its keys, a pair's type)."""


def first_problem(exc: ValidationError, model: Any) -> FormatError:
    """The first error of ``exc`` (raised validating against ``model``) as a
    :class:`FormatError`."""
    err = exc.errors(include_url=False)[0]
    spot = _locate(model, err["loc"])
    spot.path = spot.path or "<document>"
    kind = err["type"]
    value = err.get("input", MISSING)
    ctx = err.get("ctx") or {}
    bare, meta = _unwrap(spot.annotation)
    if kind in ("too_long", "too_short") and isinstance(value, list | dict) and len(value) > 10:
        value = f"<{len(value)} items>"
    if kind in ("missing", "missing_argument"):
        parent, parent_meta = _unwrap(spot.parent)
        if get_origin(parent) is tuple:  # a pair too short: say so of the pair
            path = spot.path.rsplit("[", 1)[0]
            return FormatError(path, value, _describe(parent, parent_meta))
        return FormatError(spot.path, MISSING, _with_note("a value (required key)", meta))
    if kind in ("extra_forbidden", "unexpected_keyword_argument", "invalid_key"):
        keys = _field_names(_unwrap(spot.parent)[0])
        allowed = f" (allowed: {', '.join(keys)})" if keys else ""
        return FormatError(spot.path, value, f"no such key{allowed}")
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        key, tags = _tags(bare, meta)
        choices = f"one of {', '.join(tags)}"
        if kind == "union_tag_not_found":
            return FormatError(join(spot.path, key), MISSING, f"{choices} (required key)")
        shown = value.get(key, MISSING) if isinstance(value, dict) else value
        return FormatError(join(spot.path, key), shown, choices)
    if "expected" in ctx and kind not in ("literal_error",):
        return FormatError(spot.path, value, str(ctx["expected"]))  # a validator's own words
    if kind.endswith(("_type", "_parsing")) or kind in _CONSTRAINT_ERRORS:
        return FormatError(spot.path, value, _describe(bare, meta))
    return FormatError(spot.path, value, str(err["msg"]))


_CONSTRAINT_ERRORS = frozenset(
    {
        "finite_number",
        "greater_than",
        "greater_than_equal",
        "less_than",
        "less_than_equal",
        "too_short",
        "too_long",
        "string_too_short",
        "string_too_long",
        "literal_error",
        "dataclass_exact_type",
        "model_attributes_type",
    }
)


# --------------------------------------------------------------------------- walking the model
def _locate(model: Any, loc: tuple[Any, ...]) -> _Spot:
    """Follow ``loc`` through the annotations from ``model``, skipping union tags."""
    spot = _Spot("", model)
    for item in loc:
        bare, meta = _unwrap(spot.annotation)
        member = _member(bare, meta, item)
        if member is not None:  # a discriminated union's tag: not part of the key path
            spot.annotation = member
            continue
        if item == "[key]":  # pydantic's marker for an error in a mapping's key
            continue
        spot.parent = spot.annotation
        fields = _fields(bare)
        origin = get_origin(bare)
        in_list = origin in (list, tuple) and isinstance(item, int)
        spot.path = join(spot.path, item if in_list else str(item))
        if fields is not None:
            info = fields.get(item)
            spot.annotation = Any if info is None else Annotated[info.annotation, info]
        elif in_list:
            args = get_args(bare)
            if origin is tuple and args and args[-1] is not Ellipsis:
                spot.annotation = args[item] if item < len(args) else Any
            else:
                spot.annotation = args[0] if args else Any
        elif origin is dict:
            args = get_args(bare)
            spot.annotation = args[1] if args else Any
        else:
            spot.annotation = Any
    return spot


def _unwrap(annotation: Any) -> tuple[Any, list[Any]]:
    """(bare type, metadata) of an annotation: ``Annotated`` layers collected, ``X | None``
    reduced to ``X``; ``FieldInfo`` objects contribute their constraints and themselves."""
    meta: list[Any] = []
    tp = annotation
    while True:
        if get_origin(tp) is Annotated:
            tp, *extra = get_args(tp)
            for m in extra:
                if isinstance(m, FieldInfo):
                    meta.extend(m.metadata)
                    if m.discriminator is not None:
                        meta.append(m.discriminator)
                meta.append(m)
            continue
        if _is_union(tp):
            members = [a for a in get_args(tp) if a is not type(None)]
            if len(members) == 1:
                tp = members[0]
                continue
        return tp, meta


def _is_union(tp: Any) -> bool:
    return get_origin(tp) in (typing.Union, types.UnionType)


def _fields(tp: Any) -> dict[str, FieldInfo] | None:
    """The fields of a model or pydantic dataclass, or None for any other type."""
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return dict(tp.model_fields)
    fields = getattr(tp, "__pydantic_fields__", None)
    return dict(fields) if isinstance(tp, type) and fields is not None else None


def _field_names(tp: Any) -> list[str]:
    fields = _fields(tp)
    return list(fields) if fields is not None else []


def _discriminator(meta: list[Any]) -> str | Discriminator | None:
    for m in meta:
        if isinstance(m, str | Discriminator):
            return m
    return None


def _member_tag(member: Any, key: str | None) -> str | None:
    """The tag of one union member: its ``Tag`` or the ``Literal`` of its ``key`` field."""
    bare, meta = _unwrap(member)
    for m in meta:
        if isinstance(m, Tag):
            return m.tag
    fields = _fields(bare)
    if key is not None and fields is not None and key in fields:
        lit = fields[key].annotation
        if get_origin(lit) is Literal:
            return str(get_args(lit)[0])
    return None


def _member(bare: Any, meta: list[Any], item: Any) -> Any | None:
    """The member of a discriminated union that ``item`` is the tag of, or None."""
    disc = _discriminator(meta)
    if disc is None or not _is_union(bare) or not isinstance(item, str):
        return None
    key = disc if isinstance(disc, str) else None
    for m in get_args(bare):
        if _member_tag(m, key) == item:
            return m
    return None


def _tags(bare: Any, meta: list[Any]) -> tuple[str, list[str]]:
    disc = _discriminator(meta)
    key = disc if isinstance(disc, str) else "type"
    return key, [t for t in (_member_tag(m, key) for m in get_args(bare)) if t is not None]


# --------------------------------------------------------------------------- what a type accepts
def _describe(bare: Any, meta: list[Any]) -> str:
    """What values of ``bare`` constrained by ``meta`` look like, in the format's words."""
    lo = hi = None
    lo_open = hi_open = False
    min_len = max_len = None
    allow_inf = True
    for m in meta:
        if isinstance(m, at.Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, at.Ge):
            lo, lo_open = m.ge, False
        elif isinstance(m, at.Lt):
            hi, hi_open = m.lt, True
        elif isinstance(m, at.Le):
            hi, hi_open = m.le, False
        elif isinstance(m, at.MinLen):
            min_len = m.min_length
        elif isinstance(m, at.MaxLen):
            max_len = m.max_length
        elif isinstance(m, AllowInfNan):
            allow_inf = m.allow_inf_nan
    origin = get_origin(bare)
    if bare is bool:
        text = "true or false"
    elif bare is int:
        text = "an integer" + _bounds(lo, lo_open, hi, hi_open)
    elif bare is float:
        text = ("a finite number" if not allow_inf else "a number") + _bounds(
            lo, lo_open, hi, hi_open
        )
        if allow_inf and hi is None and lo is not None:
            text += " or .inf"
    elif bare is str:
        text = "a non-empty string" if min_len else "a string"
        if max_len is not None:
            text += f" of at most {max_len} characters"
    elif origin is Literal:
        text = "one of " + ", ".join(str(a) for a in get_args(bare))
    elif origin is tuple:
        args = get_args(bare)
        text = f"a list of {len(args)} items"
        if args and all(a == args[0] for a in args):
            text += ", each " + _describe(*_unwrap(args[0]))
    elif origin is list:
        text = "a list" + _lengths(min_len, max_len)
    elif origin is dict:
        text = "a mapping" + _lengths(min_len, max_len, "entries")
    elif _fields(bare) is not None:
        text = "a mapping with the keys " + ", ".join(_field_names(bare))
    else:
        text = f"a value of type {getattr(bare, '__name__', bare)}"
    return _with_note(text, meta)


def _bounds(lo: Any, lo_open: bool, hi: Any, hi_open: bool) -> str:
    if lo is not None and hi is not None and not lo_open and not hi_open:
        return f" in [{_num(lo)}, {_num(hi)}]"
    parts = []
    if lo is not None:
        parts.append(f"{'>' if lo_open else '>='} {_num(lo)}")
    if hi is not None:
        parts.append(f"{'<' if hi_open else '<='} {_num(hi)}")
    return (" " + " and ".join(parts)) if parts else ""


def _lengths(min_len: int | None, max_len: int | None, unit: str = "items") -> str:
    if min_len and max_len is not None:
        return f" of {min_len} to {max_len} {unit}"
    if min_len:
        return f" of at least {min_len} {unit}"
    if max_len is not None:
        return f" of at most {max_len} {unit}"
    return ""


def _num(x: Any) -> str:
    return f"{x:g}" if isinstance(x, float) and math.isfinite(x) else str(x)


def _with_note(text: str, meta: list[Any]) -> str:
    """``text`` with the field's description in brackets, when it has one."""
    for m in meta:
        if isinstance(m, FieldInfo) and m.description:
            return f"{text} ({m.description})"
    return text
