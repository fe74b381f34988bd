"""Make checkout-shaped trees of symlinks around prebuilt SITL binaries.

    python sitl/checkout_from_prebuilt.py PREBUILT DEST [--board px4_sitl_sihlite]

The launchers expect what a user has after building: ``PX4_DIR/build/<board>/bin/px4`` (with its
``px4-<module>`` links and ``px4-alias.sh``) and ``etc/`` (the ROMFS) beside ``bin/``, and
``ARDUPILOT_DIR/build/sitl/bin/arducopter`` with ``Tools/autotest/default_params/copter.parm``.
A folder of prebuilt binaries laid out as ``px4/bin``, ``px4/etc``, ``ardupilot/arducopter``,
``ardupilot/default_params/copter.parm`` (the reference builds the tests use) becomes
``DEST/PX4-Autopilot`` and ``DEST/ardupilot`` of that shape, made only of symlinks, so the tests
and the benchmark run the launchers exactly as a user would. The ``px4-<module>`` links are made
afresh (``px4-<module> -> px4``), as PX4's build makes them, because a copy of a build may have
turned them into plain files. Prints ``PX4_DIR=...`` and ``ARDUPILOT_DIR=...``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DEFAULT_BOARD = "px4_sitl_sihlite"


def px4_checkout(prebuilt_px4: Path, dest: Path, board: str = DEFAULT_BOARD) -> Path:
    """``dest`` as a PX4 checkout whose only build is ``board``; returns ``dest``."""
    src_bin = prebuilt_px4 / "bin"
    if not (src_bin / "px4").is_file() or not (prebuilt_px4 / "etc").is_dir():
        raise FileNotFoundError(f"{prebuilt_px4}: expected bin/px4 and etc/")
    build = dest / "build" / board
    bindir = build / "bin"
    bindir.mkdir(parents=True)
    (bindir / "px4").symlink_to((src_bin / "px4").resolve())
    for src in sorted(src_bin.iterdir()):
        if src.name == "px4-alias.sh":
            (bindir / src.name).symlink_to(src.resolve())
        elif src.name.startswith("px4-"):
            (bindir / src.name).symlink_to("px4")
    (build / "etc").symlink_to((prebuilt_px4 / "etc").resolve())
    return dest


def ardupilot_checkout(prebuilt_ardupilot: Path, dest: Path) -> Path:
    """``dest`` as an ardupilot checkout with a built arducopter; returns ``dest``."""
    binary = prebuilt_ardupilot / "arducopter"
    parm = prebuilt_ardupilot / "default_params" / "copter.parm"
    if not binary.is_file() or not parm.is_file():
        raise FileNotFoundError(f"{prebuilt_ardupilot}: expected arducopter, default_params/")
    bindir = dest / "build" / "sitl" / "bin"
    bindir.mkdir(parents=True)
    (bindir / "arducopter").symlink_to(binary.resolve())
    params = dest / "Tools" / "autotest" / "default_params"
    params.mkdir(parents=True)
    (params / "copter.parm").symlink_to(parm.resolve())
    return dest


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("prebuilt", type=Path, help="folder with px4/ and ardupilot/")
    ap.add_argument("dest", type=Path, help="new folder for PX4-Autopilot/ and ardupilot/")
    ap.add_argument("--board", default=DEFAULT_BOARD, help="PX4 build name to use")
    ns = ap.parse_args(argv)
    try:
        px4 = px4_checkout(ns.prebuilt / "px4", ns.dest / "PX4-Autopilot", ns.board)
        ardu = ardupilot_checkout(ns.prebuilt / "ardupilot", ns.dest / "ardupilot")
    except (OSError, FileNotFoundError) as exc:
        print(f"checkout_from_prebuilt.py: {exc}", file=sys.stderr)
        return 2
    print(f"PX4_DIR={px4}")
    print(f"ARDUPILOT_DIR={ardu}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
