"""Vehicle colours: a vehicle named after a colour is drawn in it; the others share a palette."""

from __future__ import annotations

import matplotlib.colors as mcolors

from fcdapf_mav.vehicle_colours import NAMED, PALETTE, vehicle_colours


def test_colour_names_are_their_colour_in_any_case() -> None:
    assert vehicle_colours(["green", "Yellow", " blue", "RED"]) == [
        "tab:green",
        "gold",
        "tab:blue",
        "tab:red",
    ]


def test_other_names_take_the_palette_in_order_skipping_colours_in_use() -> None:
    got = vehicle_colours(["v00", "blue", "v01", "v02", "green"])
    assert got[1] == "tab:blue" and got[4] == "tab:green"
    assert got[0] == "tab:orange"  # tab:blue is blue's
    assert got[2] == "tab:red"  # tab:green is green's
    assert got[3] == "tab:purple"
    assert len(set(got)) == len(got)
    assert (
        vehicle_colours(["v00", "blue", "v01", "v02", "green"]) == got
    )  # same fleet, same colours


def test_a_large_fleet_cycles_the_palette() -> None:
    names = [f"v{i:03d}" for i in range(25)]
    got = vehicle_colours(names)
    assert got[: len(PALETTE)] == list(PALETTE)
    assert got[len(PALETTE)] == PALETTE[0]


def test_every_colour_is_one_matplotlib_draws() -> None:
    for c in (*NAMED.values(), *PALETTE):
        assert mcolors.is_color_like(c), c
