"""The compiled kinematic telemetry (``emulator/wire_kernel.py``): its frames are the codec's
frames byte for byte, its kinematics are the Python conversions, and on the wire every frame of
a flying fleet decodes, is numbered without a gap and comes at its stream's rate, signed or not.

``test_codec_matches_pymavlink.py`` holds the codec (``frame_v2``) to pymavlink for every message
the emulator sends; this file holds the kernel to the codec.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import random
import socket
from collections import Counter

import numpy as np
import pytest
from pymavlink import mavutil

from fcdapf_mav.control.api import Behaviour
from fcdapf_mav.emulator import Emulator, EmulatorConfig
from fcdapf_mav.emulator import telemetry as tm
from fcdapf_mav.emulator import wire_kernel as wk
from fcdapf_mav.emulator.codec import SigningState, frame_v2, packer, signing_now
from fcdapf_mav.emulator.harness import free_udp_ports
from fcdapf_mav.geo import GeoPoint, ned_to_geodetic
from fcdapf_mav.state import NX, PHI, PSI, THETA, VN, X

KEY = hashlib.sha256(b"fcdapf wire kernel").digest()
_RANGES = {
    wk.T_I8: (-(2**7), 2**7 - 1),
    wk.T_U8: (0, 2**8 - 1),
    wk.T_I16: (-(2**15), 2**15 - 1),
    wk.T_U16: (0, 2**16 - 1),
    wk.T_I32: (-(2**31), 2**31 - 1),
    wk.T_U32: (0, 2**32 - 1),
    wk.T_I64: (-(2**63), 2**63 - 1),
    wk.T_U64: (0, 2**64 - 1),
}


def _case_values(lay: wk.Layout, case: str, rng: random.Random) -> list:
    """Declared field values of one case: every field random (``filled``), all zero (``zeros``:
    the payload truncates to one byte), or random with the last wire item zero (``tail_zero``)."""
    types = {src: typ for src, typ, _ in lay.items}
    last_src = lay.items[-1][0]
    flat: list = []
    for src in range(lay.n_values):
        typ = types[src]
        if case == "zeros" or (case == "tail_zero" and src == last_src):
            flat.append(0.0 if typ in (wk.T_F32, wk.T_F64) else 0)
        elif typ in (wk.T_F32, wk.T_F64):
            flat.append(rng.uniform(-1e6, 1e6))
        else:
            lo, hi = _RANGES[typ]
            flat.append(rng.randint(lo, hi))
    values = []
    for start, count, is_array, _ in lay.decl:
        part = flat[start : start + count]
        values.append(part if is_array else part[0])
    return values


def _kernel_frame(lay_index: int, values: list, seq: int, signed: bool) -> bytes:
    lay = wk.LAYOUTS[lay_index]
    vf = np.zeros(wk.MAX_VALUES)
    vi = np.zeros(wk.MAX_VALUES, dtype=np.int64)
    for (start, _count, is_array, is_float), v in zip(lay.decl, values, strict=True):
        items = v if is_array else [v]
        for j, x in enumerate(items):
            if is_float:
                vf[start + j] = x
            else:  # uint64 above int64: the same 64 bits
                vi[start + j] = x - 2**64 if x >= 2**63 else x
    buf = np.zeros(wk.MAX_FRAME, dtype=np.uint8)
    n = wk.write_frame(
        buf, 0, lay_index, wk.LAYOUT_HEAD, wk.LAYOUT_ITEMS, vf, vi, seq, 42, 1, signed
    )
    return buf[:n].tobytes()


def _signer() -> SigningState:
    s = SigningState(KEY, link_id=3)
    s.timestamp = signing_now(2.0e9)  # ahead of the clock: fixed signatures
    return s


@pytest.mark.parametrize("case", ["filled", "tail_zero", "zeros"])
@pytest.mark.parametrize("name", wk.KIN_STREAMS)
def test_kernel_frames_are_the_codec_frames(name: str, case: str):
    k = wk.KIN_STREAMS.index(name)
    p = packer(name)
    rng = random.Random(f"{name}-{case}")
    for seq in (0, 200, 255):
        values = _case_values(wk.LAYOUTS[k], case, rng)
        ours = _kernel_frame(k, values, seq, signed=False)
        assert ours == frame_v2(p.msgid, p.crc_extra, p.pack(values), seq, 42, 1)
        if case == "zeros":
            assert len(ours) == wk.FRAME_OVERHEAD + 1  # truncated to the one mandatory byte
        # signed: the flag and its CRC in the kernel, the signature block in Python
        unsigned_part = _kernel_frame(k, values, seq, signed=True)
        signed = wk.KinematicWire._signed(unsigned_part, [len(unsigned_part)], _signer())
        assert signed == frame_v2(p.msgid, p.crc_extra, p.pack(values), seq, 42, 1, _signer())


OMEGA_MAX = 1000.0


def _wire(
    state: np.ndarray, origin: GeoPoint, boot_s: float = 0.0, omega: np.ndarray | None = None
) -> wk.KinematicWire:
    omega = np.full((state.shape[0], 4), 500.0) if omega is None else omega
    w = wk.KinematicWire(state, omega, 0)
    for i in range(state.shape[0]):
        w.add_vehicle(i, origin, 1.7e9 + 0.25, origin.alt_m + 1.5, boot_s, False, 4 * OMEGA_MAX**2)
    return w


def test_kinematics_are_the_python_conversions():
    """Times, position (geodetic through ``geo.ned_to_geodetic``, rounded to 1e-7 deg), motion:
    bit for bit what the same formulas give in Python."""
    rng = np.random.default_rng(7)
    state = rng.normal(0.0, 30.0, size=(64, NX))
    origin = GeoPoint(47.397742, 8.545594, 488.0)
    w = _wire(state, origin)
    for i in range(64):
        t = float(rng.uniform(0.0, 5000.0))
        k = w.refresh(i, t).tolist()
        row = state[i]
        lat, lon, alt = ned_to_geodetic(row[0], row[1], row[2], origin)
        assert k[wk.KV_T] == t
        assert k[wk.KV_BOOT_MS] == int(t * 1000.0) & 0xFFFFFFFF
        assert k[wk.KV_USEC] == int(t * 1e6)
        assert k[wk.KV_UNIX_USEC] == int((1.7e9 + 0.25 + t) * 1e6)
        assert k[wk.KV_LAT_E7] == round(lat * 1e7)
        assert k[wk.KV_LON_E7] == round(lon * 1e7)
        assert k[wk.KV_ALT] == alt
        motion = [row[X], row[X + 1], row[X + 2], row[VN], row[VN + 1], row[VN + 2]]
        motion += [row[PHI], row[THETA], row[PSI], row[9], row[10], row[11]]
        assert k[wk.KV_N : wk.KV_R + 1] == motion
        assert k[wk.KV_HOME_ALT] == origin.alt_m + 1.5
        assert k[wk.KV_THROTTLE] == 25  # every rotor at half speed
        assert (k[wk.KV_GPS_FIX], k[wk.KV_SATELLITES]) == (3, 12)


def test_a_non_finite_state_keeps_the_last_motion_at_the_current_time():
    state = np.zeros((1, NX))
    state[0, :3] = (10.0, -5.0, -3.0)
    w = _wire(state, GeoPoint(47.0, 8.0, 400.0), boot_s=2.0)
    before = w.refresh(0, 1.0).copy()
    assert before[wk.KV_LOCAL_VALID] == 0.0  # before the boot time: no local position, no fix
    assert (before[wk.KV_GPS_FIX], before[wk.KV_SATELLITES]) == (1, 3)
    state[0, 4] = math.nan
    w.omega[0, 2] = math.inf
    after = w.refresh(0, 3.0)
    assert after[wk.KV_T] == 3.0 and after[wk.KV_LOCAL_VALID] == 1.0
    assert after[wk.KV_THROTTLE] == before[wk.KV_THROTTLE] == 25
    assert after[wk.KV_N : wk.KV_ALT + 1].tolist() == before[wk.KV_N : wk.KV_ALT + 1].tolist()


def _snapshot(**fields: float) -> tm.Snapshot:
    s = tm.Snapshot(t_s=12.345, boot_ms=12345, usec=12_345_000, unix_usec=1_700_000_012_345_000)
    for name, value in fields.items():
        setattr(s, name, value)
    return s


def test_stream_values_say_what_the_messages_mean():
    enc = tm.STREAMS_BY_NAME
    moving = {
        "vn_m_s": 3.0, "ve_m_s": 4.0, "vd_m_s": -1.25, "yaw_rad": math.pi / 2,
        "lat_e7": 473977420, "lon_e7": 85455940, "alt_amsl_m": 491.0,
    }  # fmt: skip
    s = _snapshot(
        north_m=1.0, east_m=2.0, down_m=-3.0, vn_m_s=400.0, ve_m_s=-0.5, vd_m_s=-1.25,
        roll_rad=0.1, pitch_rad=-0.2, yaw_rad=-0.5, p_rad_s=0.01, q_rad_s=0.02, r_rad_s=0.03,
        lat_e7=473977420, lon_e7=85455940, alt_amsl_m=491.0, home_alt_m=488.0,
    )  # fmt: skip
    assert enc["ATTITUDE"].encode(s) == [12345, 0.1, -0.2, -0.5, 0.01, 0.02, 0.03]
    assert enc["SYSTEM_TIME"].encode(s) == [1_700_000_012_345_000, 12345]
    assert enc["TIMESYNC"].encode(s) == [0, 12_345_000_000]
    assert enc["LOCAL_POSITION_NED"].encode(s) == [12345, 1.0, 2.0, -3.0, 400.0, -0.5, -1.25]
    gpi = enc["GLOBAL_POSITION_INT"].encode(s)
    # int16 velocity clamped, negative yaw wrapped to a heading in [0, 36000) cdeg
    assert gpi == [12345, 473977420, 85455940, 491000, 3000, 32767, -50, -125, 33135]
    q = enc["ATTITUDE_QUATERNION"].encode(s)
    assert q[0] == 12345 and q[-1] == [0.0, 0.0, 0.0, 0.0]
    assert math.isclose(sum(x * x for x in q[1:5]), 1.0, rel_tol=1e-12)
    alt = enc["ALTITUDE"].encode(s)
    assert alt[:5] == [12_345_000, 491.0, 491.0, 3.0, 3.0] and math.isnan(alt[5])
    assert alt[6] == 3.0
    assert enc["VFR_HUD"].encode(_snapshot(**{**moving, "throttle_pct": 57})) == [
        5.0, 5.0, 90, 57, 491.0, 1.25,
    ]  # fmt: skip
    gps = enc["GPS_RAW_INT"].encode(_snapshot(**moving, gps_fix=3, satellites=12))
    assert gps[:11] == [12_345_000, 3, 473977420, 85455940, 491000, 80, 120, 500, 5313, 12, 491000]
    still = enc["GPS_RAW_INT"].encode(_snapshot(vn_m_s=0.1, gps_fix=1, satellites=3))
    assert (still[1], still[8], still[9]) == (1, 65535, 3)  # no fix; no course at a standstill
    s.local_valid = False
    assert enc["LOCAL_POSITION_NED"].encode(s) is None


# --- on the wire ---------------------------------------------------------------------------------
def _fly_and_capture(signing_key: bytes | None, seconds: float = 2.0):
    """Two flying PX4-like vehicles (manual clock) for ``seconds``: every decoded message and
    every frame's (sysid, seq)."""
    port = free_udp_ports(1)[0]
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", port))
    rx.setblocking(False)
    cfg = EmulatorConfig(
        n_vehicles=2,
        clock="manual",
        remote_ports=(port, port),
        local_port_base=0,
        boot_time_s=0.0,
        signing_key=signing_key,
    )
    mav = mavutil.mavlink.MAVLink(None)
    if signing_key is not None:
        mav.signing.secret_key = signing_key  # pymavlink then rejects a bad signature
    messages = []
    with Emulator(cfg) as emu:

        def go(e: Emulator) -> None:
            for v in e.vehicles:
                v.arm(force=True)
                v.set_behaviour(Behaviour.TAKEOFF, alt_m=3.0)

        emu.call(go)
        for _ in range(round(seconds / 0.1)):
            emu.advance(0.1)
            while True:
                try:
                    data = rx.recv(65535)
                except BlockingIOError:
                    break
                messages.extend(mav.parse_buffer(data) or [])
    rx.close()
    return messages


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_every_frame_decodes_in_order_at_its_rate(signed: bool):
    messages = _fly_and_capture(KEY if signed else None)
    assert messages and all(m.get_type() != "BAD_DATA" for m in messages)
    per_vehicle: dict[int, list] = {}
    for m in messages:
        per_vehicle.setdefault(m.get_srcSystem(), []).append(m)
        if signed:
            assert m.get_signed(), m.get_type()
    assert sorted(per_vehicle) == [1, 2]
    for sysid, ms in per_vehicle.items():
        seqs = [m.get_seq() for m in ms]
        gaps = [(a, b) for a, b in itertools.pairwise(seqs) if b != (a + 1) & 0xFF]
        assert not gaps, f"vehicle {sysid}: sequence gaps {gaps[:5]}"
        counts = Counter(m.get_type() for m in ms)
        for d in tm.STREAMS:
            if not d.status:  # the kernel's streams: 2 s at the PX4 default rate
                assert abs(counts[d.name] - 2.0 * d.px4_hz) <= 1, (sysid, d.name, counts[d.name])
        heights = [-m.z for m in ms if m.get_type() == "LOCAL_POSITION_NED"]
        assert heights[-1] > heights[0] + 0.5  # it climbs: the frames carry the flight
