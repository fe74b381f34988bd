"""The building blocks of the file models: a strict base class and constrained value types.

YAML gives ``int``, ``float``, ``str``, ``bool``, ``None``, lists and mappings (and dates for
text that looks like one). Every leaf type here is *strict*: a number is an ``int`` or ``float``
and never ``true`` or ``"5"``, an integer is never ``5.0``, a string is never a date; a typo never
silently becomes something else. Containers are not strict so that a YAML list can fill a pair.
``Number`` is finite: YAML's ``.nan`` and ``.inf`` are rejected except where a type says
``OrInf``. Unknown keys are errors everywhere (``extra="forbid"``).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AllowInfNan, BaseModel, ConfigDict, Field, Strict

from fcdapf_mav.fileformat.limits import MAX_COORDINATE, MAX_NAME_CHARS, MAX_TEXT_CHARS

SECTION_CONFIG = ConfigDict(extra="forbid")
"""Configuration of the file sections that are pydantic dataclasses (``Rates``, ``SimSpec``,
...): the same classes the code uses, so the file and the program cannot disagree."""


class FileModel(BaseModel):
    """A section of a file that has no class of its own in the program (frozen, no extra keys)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


Number = Annotated[float, Strict(), AllowInfNan(False)]
"""A finite number (an ``int`` is accepted and becomes a ``float``)."""
NumberOrInf = Annotated[float, Strict()]
"""A number or ``.inf`` (NaN is rejected by the bounds of the fields that use it)."""
Positive = Annotated[float, Strict(), AllowInfNan(False), Field(gt=0)]
"""A finite number > 0."""
PositiveOrInf = Annotated[float, Strict(), Field(gt=0)]
"""A number > 0 or ``.inf`` (``nan > 0`` is false, so NaN is rejected)."""
NonNegative = Annotated[float, Strict(), AllowInfNan(False), Field(ge=0)]
"""A finite number >= 0."""
Integer = Annotated[int, Strict()]
"""An integer (not a bool, not a float)."""
Bool = Annotated[bool, Strict()]
"""``true`` or ``false``."""
Name = Annotated[str, Strict(), Field(min_length=1, max_length=MAX_NAME_CHARS)]
"""A non-empty name of at most ``MAX_NAME_CHARS`` characters."""
Text = Annotated[str, Strict(), Field(max_length=MAX_TEXT_CHARS)]
"""Free text of at most ``MAX_TEXT_CHARS`` characters."""
PathText = Annotated[str, Strict(), Field(min_length=1, max_length=MAX_TEXT_CHARS)]
"""A non-empty file name or connection string of at most ``MAX_TEXT_CHARS`` characters."""
Coordinate = Annotated[
    float, Strict(), AllowInfNan(False), Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE)
]
"""A position component within ``MAX_COORDINATE`` of the origin."""
Size = Annotated[float, Strict(), AllowInfNan(False), Field(gt=0, le=MAX_COORDINATE)]
"""A length or radius > 0 and at most ``MAX_COORDINATE``."""
NonNegativeSize = Annotated[float, Strict(), AllowInfNan(False), Field(ge=0, le=MAX_COORDINATE)]
"""A length or radius >= 0 and at most ``MAX_COORDINATE``."""
Pair = Annotated[tuple[Coordinate, Coordinate], Strict(False)]
"""A point ``[a, b]`` (a YAML list of two coordinates)."""
