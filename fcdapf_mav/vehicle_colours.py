"""One colour per vehicle, the same in every picture that draws vehicles.

The paper names its vehicles by colour (green, yellow, blue), so a vehicle whose name is a colour
is drawn in that colour: the track of ``green`` is green in the log export's ``trajectory.png`` and
in the planner's figures alike. Any other vehicle gets the next colour of a fixed palette, in the
order the vehicles are given, skipping palette colours a colour-named vehicle already uses, so two
vehicles never share a colour while the palette lasts and the same fleet always gets the same
colours. Colours are matplotlib colour strings; matplotlib itself is only needed to draw them.
"""

from __future__ import annotations

from collections.abc import Sequence

NAMED: dict[str, str] = {
    "red": "tab:red",
    "green": "tab:green",
    "blue": "tab:blue",
    "yellow": "gold",
    "orange": "tab:orange",
    "purple": "tab:purple",
    "violet": "darkviolet",
    "brown": "tab:brown",
    "pink": "tab:pink",
    "grey": "tab:gray",
    "gray": "tab:gray",
    "olive": "tab:olive",
    "cyan": "tab:cyan",
    "magenta": "m",
    "black": "k",
    "white": "0.85",
}
"""Vehicle name (lower case) -> the colour drawn for it. Shades readable on a white map: pure
yellow and white would vanish, so yellow is gold and white a light grey (with a dark edge)."""

PALETTE: tuple[str, ...] = (
    "tab:blue",
    "tab:orange",
    "tab:green",
    "tab:red",
    "tab:purple",
    "tab:brown",
    "tab:pink",
    "tab:gray",
    "tab:olive",
    "tab:cyan",
)
"""Colours for vehicles whose name is not a colour, in this order (matplotlib's ``tab10``)."""


def colour_of_name(name: str) -> str | None:
    """The colour a vehicle named ``name`` is drawn in, or ``None`` if the name is no colour."""
    return NAMED.get(name.strip().lower())


def vehicle_colours(names: Sequence[str]) -> list[str]:
    """Colour per vehicle, in the order of ``names`` (see the module docstring)."""
    own = [colour_of_name(n) for n in names]
    taken = {c for c in own if c is not None}
    free = [c for c in PALETTE if c not in taken] or list(PALETTE)
    out: list[str] = []
    k = 0
    for c in own:
        if c is None:
            c = free[k % len(free)]
            k += 1
        out.append(c)
    return out
