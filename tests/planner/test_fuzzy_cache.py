"""The compiled fuzzy surface is kept between processes: read back, it is the same surface to the
last bit; a broken or foreign cache file is recompiled, an unwritable folder only costs time."""

from __future__ import annotations

import numpy as np
import pytest

from fcdapf_mav.planner import fuzzy


@pytest.fixture(scope="module")
def compiled() -> fuzzy.FuzzySurface:
    """The default rule base compiled here, once (seconds)."""
    return fuzzy.compile_surface()


@pytest.fixture
def fresh(monkeypatch: pytest.MonkeyPatch, tmp_path, compiled):
    """``default_surface`` with an empty process cache, its disk cache in ``tmp_path``, and a
    compiler that hands out the module's compiled surface and counts its calls."""
    calls = []

    def compile_once() -> fuzzy.FuzzySurface:
        calls.append(1)
        return compiled

    monkeypatch.setenv(fuzzy.CACHE_ENV, str(tmp_path))
    monkeypatch.setattr(fuzzy, "compile_surface", compile_once)
    fuzzy.default_surface.cache_clear()
    yield tmp_path, calls
    fuzzy.default_surface.cache_clear()


def same(a: fuzzy.FuzzySurface, b: fuzzy.FuzzySurface) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a.axes, b.axes, strict=True)) and (
        np.array_equal(a.speed_frac, b.speed_frac) and np.array_equal(a.turn_rad, b.turn_rad)
    )


def cached_file(folder) -> object:
    (path,) = folder.glob("fuzzy-surface-*.npz")
    return path


def test_the_cached_surface_is_the_compiled_one(fresh, compiled):
    folder, calls = fresh
    assert not list(folder.iterdir())
    first = fuzzy.default_surface()
    fuzzy.default_surface.cache_clear()
    second = fuzzy.default_surface()  # read from the file this time
    assert calls == [1] and same(first, compiled) and same(second, compiled)
    assert second is not compiled
    x = (np.array([0.3, 7.0, 30.0]), np.array([0.0, 2.5, 11.0]), np.array([-3.5, 0.1, 1.0]))
    for u, v in zip(second.lookup(*x), compiled.lookup(*x), strict=True):
        np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("damage", [b"not a zip file", b""], ids=["garbage", "empty"])
def test_a_broken_cache_file_is_recompiled_and_replaced(fresh, compiled, damage, caplog):
    folder, calls = fresh
    fuzzy.default_surface()
    cached_file(folder).write_bytes(damage)
    fuzzy.default_surface.cache_clear()
    assert same(fuzzy.default_surface(), compiled) and calls == [1, 1]
    assert "ignoring the unreadable fuzzy-surface cache" in caplog.text
    fuzzy.default_surface.cache_clear()
    assert same(fuzzy.default_surface(), compiled) and calls == [1, 1]  # whole again


def test_a_surface_of_the_wrong_shape_is_not_used(fresh, compiled, caplog):
    folder, calls = fresh
    fuzzy.default_surface()
    zeros = {f"axis{k}": np.arange(3.0) for k in range(3)}
    np.savez(cached_file(folder), **zeros, speed_frac=np.zeros((3, 3, 3)), turn_rad=np.zeros(2))
    fuzzy.default_surface.cache_clear()
    assert same(fuzzy.default_surface(), compiled) and calls == [1, 1]
    assert "not a whole surface" in caplog.text


def test_off_and_unwritable_folders_compile_without_a_file(fresh, compiled, monkeypatch):
    folder, calls = fresh
    blocker = folder / "file"
    blocker.write_text("a file where the cache folder would go")
    for value in ("off", str(blocker / "sub")):
        monkeypatch.setenv(fuzzy.CACHE_ENV, value)
        fuzzy.default_surface.cache_clear()
        assert fuzzy.cache_dir() == (None if value == "off" else blocker / "sub")
        assert same(fuzzy.default_surface(), compiled)
    assert calls == [1, 1] and sorted(p.name for p in folder.iterdir()) == ["file"]


def test_the_key_follows_the_rule_base_source():
    assert len(fuzzy._surface_key()) == 20 and fuzzy._surface_key() == fuzzy._surface_key()
