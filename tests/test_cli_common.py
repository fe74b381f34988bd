"""The shared argparse types: every tool says the same thing about the same bad number."""

from __future__ import annotations

import argparse

import pytest

from fcdapf_mav.cli_common import integer, number


@pytest.mark.parametrize(
    ("parse", "text", "value"),
    [
        (integer(1), "3", 3),
        (integer(0, 65535, "a port"), "65535", 65535),
        (integer(), "-7", -7),
        (number(0.0, low_open=True), "0.5", 0.5),
        (number(0.0, 1.0), "0", 0.0),
        (number(0.0, 1.0), "1", 1.0),
    ],
)
def test_good_values_pass(parse, text, value):
    assert parse(text) == value


@pytest.mark.parametrize(
    ("parse", "text", "message"),
    [
        (integer(1), "x", "'x' is not an integer"),
        (integer(1), "0", "0 is not >= 1"),
        (integer(0, 65535, "a port"), "70000", "70000 is not in [0, 65535] (a port)"),
        (integer(0, 65535, "a port"), "1.5", "'1.5' is not an integer (a port)"),
        (number(0.0, low_open=True), "0", "0 is not > 0"),
        (number(0.0, low_open=True), "nan", "nan is not > 0"),
        (number(0.0, 1.0, "a probability"), "1.5", "1.5 is not in [0, 1] (a probability)"),
        (number(0.0, 1.0), "inf", "inf is not in [0, 1]"),
        (number(None, 10.0), "11", "11 is not <= 10"),
    ],
)
def test_bad_values_name_the_value_and_the_range(parse, text, message):
    with pytest.raises(argparse.ArgumentTypeError) as e:
        parse(text)
    assert str(e.value) == message
