"""Fuzzy navigation (paper sec. II.C): a scikit-fuzzy Mamdani rule base, compiled into a lookup
surface.

The paper steers each quadrotor by "a reference value of grid spacing obtained from the fuzzy
algorithm". Here the rule base maps three inputs to two outputs:

==================  ===========  =============================================================
input               universe     terms (membership functions, breakpoints in the unit)
==================  ===========  =============================================================
dist_goal_m         0 .. 25 m    near trap(0, 0, 1, 3); medium tri(1.5, 4, 8);
                                 far trap(5, 8, 25, 25)
clearance_m         0 .. 10 m    danger trap(0, 0, 0.5, 2); close tri(0.5, 2.5, 5);
                                 safe trap(3, 6, 10, 10)
heading_error_rad   -pi .. pi    NB trap(-pi, -pi, -1.2, -0.5); NS tri(-1.2, -0.5, 0);
                                 Z tri(-0.5, 0, 0.5); PS tri(0, 0.5, 1.2); PB trap(0.5, 1.2, pi, pi)
==================  ===========  =============================================================

==================  ===========  =============================================================
output              universe     terms
==================  ===========  =============================================================
speed_frac          0 .. 1.2     stop tri(0, 0, 0.15); slow tri(0.05, 0.3, 0.55);
                                 medium tri(0.4, 0.65, 0.9); fast tri(0.8, 1.0, 1.2)
turn_rad            -1.2 .. 1.2  NB tri(-1.2, -0.8, -0.4); NS tri(-0.7, -0.35, 0);
                                 Z tri(-0.35, 0, 0.35); PS tri(0, 0.35, 0.7); PB tri(0.4, 0.8, 1.2)
==================  ===========  =============================================================

``speed_frac`` times the cruise speed is the commanded speed; times the planner period it is the
step to the next setpoint, i.e. the paper's reference grid spacing (in cells after dividing by the
cell size). ``turn_rad`` is the heading correction applied in one planner tick to the commanded
heading, toward the direction of the cell the cell-decomposition layer chose; ``heading_error_rad``
is that direction minus the current commanded heading.

Rules (AND = min, OR = max, Mamdani min implication, max aggregation, centroid):

1. heading Z and goal far and clearance safe -> speed fast
2. heading Z and goal medium -> speed medium
3. goal near -> speed slow
4. clearance close -> speed medium
5. clearance danger -> speed slow
6. heading NS or PS -> speed medium
7. heading NB or PB -> speed slow
8. goal near and heading (NB or PB) -> speed stop
9. heading X -> turn X, for X in NB, NS, Z, PS, PB (five rules)

Every input value fires at least one speed rule and one turn rule, so both outputs are defined on
the whole input box. ``compute()`` of skfuzzy costs milliseconds, so :func:`compile_surface`
evaluates the rule base once on a rectilinear grid (all breakpoints plus a uniform refinement) and
:class:`FuzzySurface` interpolates it trilinearly, vectorised over vehicles. The interpolation
agrees with ``compute()`` within :data:`LOOKUP_TOLERANCE` (tested on random points).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import tempfile
import warnings
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl

from fcdapf_mav.planner import kernels
from fcdapf_mav.planner.geometry import clamp

logger = logging.getLogger(__name__)

DIST_MAX_M = 25.0
CLEARANCE_MAX_M = 10.0
PI = float(np.pi)

DIST_TERMS = {
    "near": (0.0, 0.0, 1.0, 3.0),
    "medium": (1.5, 4.0, 8.0),
    "far": (5.0, 8.0, 25.0, 25.0),
}
CLEARANCE_TERMS = {
    "danger": (0.0, 0.0, 0.5, 2.0),
    "close": (0.5, 2.5, 5.0),
    "safe": (3.0, 6.0, 10.0, 10.0),
}
HEADING_TERMS = {
    "NB": (-PI, -PI, -1.2, -0.5),
    "NS": (-1.2, -0.5, 0.0),
    "Z": (-0.5, 0.0, 0.5),
    "PS": (0.0, 0.5, 1.2),
    "PB": (0.5, 1.2, PI, PI),
}
SPEED_TERMS = {
    "stop": (0.0, 0.0, 0.15),
    "slow": (0.05, 0.3, 0.55),
    "medium": (0.4, 0.65, 0.9),
    "fast": (0.8, 1.0, 1.2),
}
TURN_TERMS = {
    "NB": (-1.2, -0.8, -0.4),
    "NS": (-0.7, -0.35, 0.0),
    "Z": (-0.35, 0.0, 0.35),
    "PS": (0.0, 0.35, 0.7),
    "PB": (0.4, 0.8, 1.2),
}

LOOKUP_TOLERANCE = {"speed_frac": 0.03, "turn_rad": 0.01}
"""Maximum |lookup - compute()| on the input box (speed fraction, rad), checked by the tests."""

_SKFUZZY_NUMPY_DEPRECATION = "Passing more than 2 positional arguments to np.maximum"


def _mf(universe: np.ndarray, pts: tuple[float, ...]) -> np.ndarray:
    return fuzz.trimf(universe, list(pts)) if len(pts) == 3 else fuzz.trapmf(universe, list(pts))


def build_control_system() -> ctrl.ControlSystem:
    """The rule base of the module docstring as a ``skfuzzy.control.ControlSystem``."""
    dist = ctrl.Antecedent(np.linspace(0.0, DIST_MAX_M, 251), "dist_goal_m")
    clear = ctrl.Antecedent(np.linspace(0.0, CLEARANCE_MAX_M, 201), "clearance_m")
    head = ctrl.Antecedent(np.linspace(-PI, PI, 361), "heading_error_rad")
    speed = ctrl.Consequent(np.linspace(0.0, 1.2, 121), "speed_frac")
    turn = ctrl.Consequent(np.linspace(-1.2, 1.2, 241), "turn_rad")
    for var, terms in (
        (dist, DIST_TERMS),
        (clear, CLEARANCE_TERMS),
        (head, HEADING_TERMS),
        (speed, SPEED_TERMS),
        (turn, TURN_TERMS),
    ):
        for label, pts in terms.items():
            var[label] = _mf(var.universe, pts)
    rules = [
        ctrl.Rule(head["Z"] & dist["far"] & clear["safe"], speed["fast"]),
        ctrl.Rule(head["Z"] & dist["medium"], speed["medium"]),
        ctrl.Rule(dist["near"], speed["slow"]),
        ctrl.Rule(clear["close"], speed["medium"]),
        ctrl.Rule(clear["danger"], speed["slow"]),
        ctrl.Rule(head["NS"] | head["PS"], speed["medium"]),
        ctrl.Rule(head["NB"] | head["PB"], speed["slow"]),
        ctrl.Rule(dist["near"] & (head["NB"] | head["PB"]), speed["stop"]),
    ]
    rules += [ctrl.Rule(head[label], turn[label]) for label in HEADING_TERMS]
    return ctrl.ControlSystem(rules)


def evaluate_exact(
    system: ctrl.ControlSystem,
    dist_goal_m: np.ndarray,
    clearance_m: np.ndarray,
    heading_error_rad: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Evaluate the rule base with skfuzzy's ``compute()`` on arrays of inputs (same shape).

    Inputs are clipped to the universes (skfuzzy clamps memberships the same way) and the heading is
    wrapped to ``[-pi, pi]``. Returns ``(speed_frac, turn_rad)`` of the input shape.
    """
    d, c, h = _prepare(dist_goal_m, clearance_m, heading_error_rad)
    shape = d.shape
    sim = ctrl.ControlSystemSimulation(system)
    with warnings.catch_warnings():
        # scikit-fuzzy 0.5 calls np.maximum(a, b, out) positionally; NumPy >= 2.3 deprecates it.
        warnings.filterwarnings("ignore", message=_SKFUZZY_NUMPY_DEPRECATION)
        if d.size == 1:
            sim.input["dist_goal_m"] = float(d.ravel()[0])
            sim.input["clearance_m"] = float(c.ravel()[0])
            sim.input["heading_error_rad"] = float(h.ravel()[0])
            sim.compute()
            return (
                np.full(shape, float(sim.output["speed_frac"])),
                np.full(shape, float(sim.output["turn_rad"])),
            )
        sim.input["dist_goal_m"] = d.ravel()
        sim.input["clearance_m"] = c.ravel()
        sim.input["heading_error_rad"] = h.ravel()
        sim.compute()
    return (
        np.asarray(sim.output["speed_frac"]).reshape(shape),
        np.asarray(sim.output["turn_rad"]).reshape(shape),
    )


class ExactFuzzy:
    """One-point-at-a-time ``compute()`` with a reused simulation: the cost the lookup avoids."""

    def __init__(self, system: ctrl.ControlSystem | None = None) -> None:
        self._sim = ctrl.ControlSystemSimulation(system or build_control_system())

    def __call__(
        self, dist_goal_m: float, clearance_m: float, heading_error_rad: float
    ) -> tuple[float, float]:
        """``(speed_frac, turn_rad)`` for one input triple (units as in the module table)."""
        d, c, h = (float(v) for v in _prepare(dist_goal_m, clearance_m, heading_error_rad))
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=_SKFUZZY_NUMPY_DEPRECATION)
            self._sim.input["dist_goal_m"] = d
            self._sim.input["clearance_m"] = c
            self._sim.input["heading_error_rad"] = h
            self._sim.compute()
        return float(self._sim.output["speed_frac"]), float(self._sim.output["turn_rad"])


def _prepare(
    d: np.ndarray | float, c: np.ndarray | float, h: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    d = clamp(np.asarray(d, dtype=np.float64), 0.0, DIST_MAX_M)
    c = clamp(np.asarray(c, dtype=np.float64), 0.0, CLEARANCE_MAX_M)
    h = np.asarray(h, dtype=np.float64)
    h = np.where(np.abs(h) > PI, (h + PI) % (2.0 * PI) - PI, h)
    d, c, h = np.broadcast_arrays(d, c, h)
    return d, c, h


def default_axes() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lookup-grid nodes: every membership breakpoint plus a uniform refinement per input."""

    def nodes(terms: dict[str, tuple[float, ...]], lo: float, hi: float, n: int) -> np.ndarray:
        pts = np.array([p for t in terms.values() for p in t])
        return np.union1d(np.linspace(lo, hi, n), pts)

    return (
        np.union1d(nodes(DIST_TERMS, 0.0, 8.0, 17), [DIST_MAX_M]),
        np.union1d(nodes(CLEARANCE_TERMS, 0.0, 6.0, 11), [CLEARANCE_MAX_M]),
        np.union1d(nodes(HEADING_TERMS, -1.6, 1.6, 25), [-PI, PI]),
    )


@dataclass(frozen=True, eq=False)
class FuzzySurface:
    """The rule base sampled on a rectilinear grid; :meth:`lookup` interpolates it trilinearly."""

    axes: tuple[np.ndarray, np.ndarray, np.ndarray]
    """Nodes of ``dist_goal_m`` (m), ``clearance_m`` (m), ``heading_error_rad`` (rad),
    increasing."""
    speed_frac: np.ndarray
    """``(n_dist, n_clear, n_head)`` speed fraction at the nodes."""
    turn_rad: np.ndarray
    """``(n_dist, n_clear, n_head)`` heading correction at the nodes (rad)."""

    def __post_init__(self) -> None:
        table = np.stack([self.speed_frac, self.turn_rad], axis=-1).reshape(-1, 2)
        object.__setattr__(self, "_table", np.ascontiguousarray(table))
        object.__setattr__(
            self, "axes", tuple(np.ascontiguousarray(a, dtype=np.float64) for a in self.axes)
        )

    def lookup(
        self, dist_goal_m: np.ndarray, clearance_m: np.ndarray, heading_error_rad: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(speed_frac, turn_rad)`` for inputs of any common shape (clipped, heading wrapped).

        Trilinear interpolation (compiled: ``kernels.trilinear_lookup``): each input becomes a
        fractional node index by ``np.interp``'s formula (clamped to the axis, which is the
        universes' clipping), then the 8 surrounding nodes of both outputs are blended.
        """
        h = np.asarray(heading_error_rad, dtype=np.float64)
        if (np.abs(h) > PI).any():
            h = np.where(np.abs(h) > PI, (h + PI) % (2.0 * PI) - PI, h)
        d = np.asarray(dist_goal_m, dtype=np.float64)
        c = np.asarray(clearance_m, dtype=np.float64)
        if d.ndim == 1 and d.shape == c.shape == h.shape:  # a tick's (N,): nothing to broadcast
            shape = d.shape
            d, c, h = (np.ascontiguousarray(a) for a in (d, c, h))
        else:
            d, c, h = np.broadcast_arrays(d, c, h)
            shape = d.shape
            d, c, h = np.ravel(d), np.ravel(c), np.ravel(h)
        out = kernels.trilinear_lookup(d, c, h, *self.axes, self._table)
        return out[:, 0].reshape(shape), out[:, 1].reshape(shape)


def compile_surface(
    system: ctrl.ControlSystem | None = None,
    axes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> FuzzySurface:
    """Evaluate the rule base once on every node of ``axes`` (default :func:`default_axes`)."""
    system = system or build_control_system()
    axes = axes or default_axes()
    grids = np.meshgrid(*axes, indexing="ij")
    speed, turn = evaluate_exact(system, *grids)
    logger.debug("compiled fuzzy surface on %d nodes", speed.size)
    return FuzzySurface(axes=axes, speed_frac=speed, turn_rad=turn)


CACHE_ENV = "FCDAPF_CACHE_DIR"
"""Environment variable naming the folder of the compiled-surface cache (``off``: no cache)."""


def cache_dir() -> Path | None:
    """Where the compiled default surface is kept between processes: ``$FCDAPF_CACHE_DIR``, else
    ``$XDG_CACHE_HOME/fcdapf-mav``, else ``~/.cache/fcdapf-mav``; ``None`` if set to ``off``."""
    env = os.environ.get(CACHE_ENV)
    if env is not None:
        return None if env.strip().lower() == "off" else Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "fcdapf-mav"


def _surface_key() -> str:
    """What the default surface depends on: this module's source (the rule base, the axes and
    the evaluation) and the versions of scikit-fuzzy and NumPy that evaluate it."""
    h = hashlib.sha256(Path(__file__).read_bytes())
    h.update(f"skfuzzy {getattr(fuzz, '__version__', '?')} numpy {np.__version__}".encode())
    return h.hexdigest()[:20]


def _load_cached(path: Path) -> FuzzySurface | None:
    """The surface stored at ``path``, or ``None`` if there is none or it is not a whole one."""
    try:
        with np.load(path, allow_pickle=False) as f:
            axes = tuple(np.array(f[f"axis{k}"], dtype=np.float64) for k in range(3))
            speed = np.array(f["speed_frac"], dtype=np.float64)
            turn = np.array(f["turn_rad"], dtype=np.float64)
    except (OSError, EOFError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        if path.exists():
            logger.warning("ignoring the unreadable fuzzy-surface cache %s (%s)", path, exc)
        return None
    shape = tuple(a.size for a in axes)
    if (
        speed.shape != shape
        or turn.shape != shape
        or not (np.isfinite(speed).all() and np.isfinite(turn).all())
    ):
        logger.warning("ignoring the fuzzy-surface cache %s: not a whole surface", path)
        return None
    return FuzzySurface(axes=axes, speed_frac=speed, turn_rad=turn)  # type: ignore[arg-type]


def _store(path: Path, surface: FuzzySurface) -> None:
    """Write ``surface`` to ``path`` whole or not at all (a temporary file renamed into place);
    a folder that cannot be written only costs the next process the compilation."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, suffix=".tmp", delete=False) as tmp:
            np.savez(
                tmp,
                axis0=surface.axes[0],
                axis1=surface.axes[1],
                axis2=surface.axes[2],
                speed_frac=surface.speed_frac,
                turn_rad=surface.turn_rad,
            )
        os.replace(tmp.name, path)
    except OSError as exc:
        logger.debug("fuzzy-surface cache not written to %s: %s", path, exc)


@functools.lru_cache(maxsize=1)
def default_surface() -> FuzzySurface:
    """The default rule base compiled once per machine: seconds of scikit-fuzzy the first time,
    then read from :func:`cache_dir` (the same numbers: the cache holds the float64 nodes, and is
    keyed by everything they depend on), and kept for the process."""
    folder = cache_dir()
    path = None if folder is None else folder / f"fuzzy-surface-{_surface_key()}.npz"
    if path is not None:
        cached = _load_cached(path)
        if cached is not None:
            return cached
    surface = compile_surface()
    if path is not None:
        _store(path, surface)
    return surface
