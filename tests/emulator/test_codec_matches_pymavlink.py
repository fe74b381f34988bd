"""The emulator's own MAVLink 2 framing, truncation, CRC and signing (``emulator/codec.py``)
against pymavlink's, byte for byte, for every message type the emulator sends.

The list of messages is read from the emulator itself: every stream of ``telemetry.STREAMS`` plus
every message name passed as a literal to ``send(link, "NAME", ...)`` or ``packer("NAME")``
anywhere in ``fcdapf_mav/emulator/`` (found by parsing the source), so a new message type is
covered without touching this file. Each message is framed with the same system id, component id
and sequence number by both implementations, unsigned and signed (same key, link id and
timestamp), with these field values:

- ``filled``: every field non-zero, extension fields, arrays and strings included;
- ``no_extensions``: the same with the MAVLink 2 extension fields zero (a sender that does not
  fill them), for messages that have extensions;
- ``tail_zero``: the extensions and the last base field on the wire zero, so MAVLink 2 truncation
  cuts into the base payload;
- ``zeros``: every field zero (the payload shrinks to its one mandatory byte);
- ``flying`` / ``on_ground``: what the emulator's own encoders make of a vehicle in flight or at
  rest, and the values the emulator sends outside the telemetry streams (acks, parameters, text).

pymavlink then decodes the emulator's bytes (verifying the signature when signed) and every field
must come back as sent.
"""

from __future__ import annotations

import ast
import hashlib
import math
import struct
import zlib
from pathlib import Path
from typing import Any

import pytest

from fcdapf_mav.emulator import codec
from fcdapf_mav.emulator import telemetry as tm
from fcdapf_mav.emulator.codec import FrameParser, SigningState, frame_v2, mavlink, packer
from fcdapf_mav.emulator.config import PX4_SITL_HOME
from fcdapf_mav.emulator.px4 import Px4Flavour
from fcdapf_mav.emulator.traffic import TrafficSpec

SYSID = 42
COMPID = mavlink.MAV_COMP_ID_AUTOPILOT1
KEY = hashlib.sha256(b"fcdapf codec cross-check").digest()
LINK_ID = 7
SIGN_TIMESTAMP = codec.signing_now(2.0e9)
"""A fixed signing time (2033) ahead of the clock: the emulator's ``max(last + 1, now)`` is it."""


# --- which messages the emulator sends ---------------------------------------------------------
def _literal(node: ast.expr) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def sent_message_names() -> list[str]:
    """Every message type the emulator can put on the wire, read from its own source."""
    names = {d.name for d in tm.STREAMS}
    for path in sorted(Path(codec.__file__).parent.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if not isinstance(node, ast.Call):
                continue
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if called == "send" and len(node.args) >= 2:
                name = _literal(node.args[1])
            elif called == "packer" and node.args:
                name = _literal(node.args[0])
            else:
                continue
            if name is not None:
                names.add(name)
    return sorted(names)


SENT = sent_message_names()


def message_class(name: str) -> type[mavlink.MAVLink_message]:
    return mavlink.mavlink_map[getattr(mavlink, f"MAVLINK_MSG_ID_{name}")]


# --- field values -------------------------------------------------------------------------------
_INT_RANGES = {
    "int8_t": (-(2**7), 2**7 - 1),
    "uint8_t": (0, 2**8 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
    "uint64_t": (0, 2**64 - 1),
}
_SIZES = {"char": 1, "float": 4, "double": 8} | {
    t: int(t.removeprefix("u").removeprefix("int").removesuffix("_t")) // 8 for t in _INT_RANGES
}


def _scalar(ftype: str, salt: str) -> int | float:
    """A deterministic non-zero value of MAVLink type ``ftype`` spread over its whole range."""
    h = zlib.crc32(salt.encode())
    if ftype in ("float", "double"):
        return ((h % 2_000_001) - 1_000_000) * 1.0e-3 + 1.0e-4  # inexact in float32 on purpose
    lo, hi = _INT_RANGES[ftype]
    return lo + 1 + (h * 0x9E37_79B9_7F4A_7C15) % (hi - lo)


def _wire_fields(cls: type[mavlink.MAVLink_message]) -> list[tuple[str, str, int]]:
    """(name, type, array length or 0) in wire order. pymavlink's ``fieldtypes`` is in
    declaration order, its ``array_lengths`` in wire order."""
    types = dict(zip(cls.fieldnames, cls.fieldtypes, strict=True))
    return [
        (f, types[f], n) for f, n in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True)
    ]


def _field_value(cls: type[mavlink.MAVLink_message], i: int, zero: bool) -> Any:
    name, ftype = cls.fieldnames[i], cls.fieldtypes[i]
    n = cls.array_lengths[cls.ordered_fieldnames.index(name)]
    salt = f"{cls.msgname}.{name}"
    if ftype == "char":
        return b"" if zero else (f"{cls.msgname} {name} " * n).encode()[:n]
    if n:
        return [0] * n if zero else [_scalar(ftype, f"{salt}[{k}]") for k in range(n)]
    return 0 if zero else _scalar(ftype, salt)


def base_field_count(cls: type[mavlink.MAVLink_message]) -> int:
    """Fields before the MAVLink 2 extensions. CRC_EXTRA covers exactly these (in wire order), so
    the longest wire-order prefix whose CRC is pymavlink's ``crc_extra`` is the base."""
    wire = _wire_fields(cls)
    for k in range(len(wire), 0, -1):
        crc = mavlink.x25crc(f"{cls.msgname} ".encode())
        for name, ftype, n in wire[:k]:
            crc.accumulate(f"{ftype} ".encode())
            crc.accumulate(f"{name} ".encode())
            if n:
                crc.accumulate([n])
        if (crc.crc & 0xFF) ^ (crc.crc >> 8) == cls.crc_extra:
            return k
    raise AssertionError(f"{cls.msgname}: no field prefix reproduces crc_extra {cls.crc_extra}")


def base_wire_size(cls: type[mavlink.MAVLink_message]) -> int:
    """Payload bytes of the base (non-extension) fields."""
    return sum(_SIZES[t] * max(1, n) for _, t, n in _wire_fields(cls)[: base_field_count(cls)])


def generated_values(cls: type[mavlink.MAVLink_message], case: str) -> list:
    """Field values (declaration order) of one generated case (see the module docstring)."""
    base = base_field_count(cls)
    extensions = set(cls.ordered_fieldnames[base:])
    last_slot = cls.ordered_fieldnames[base - 1]  # the last base field on the wire
    values = []
    for i, name in enumerate(cls.fieldnames):
        zero = (
            case == "zeros"
            or (case == "no_extensions" and name in extensions)
            or (case == "tail_zero" and (name in extensions or name == last_slot))
        )
        values.append(_field_value(cls, i, zero))
    return values


def _flying_snapshot() -> tm.Snapshot:
    """A PX4 vehicle 10 m up in OFFBOARD, moving north-west, battery part used."""
    return tm.Snapshot(
        t_s=73.25,
        boot_ms=73_250,
        usec=73_250_000,
        unix_usec=1_700_000_073_250_000,
        north_m=12.5,
        east_m=-7.25,
        down_m=-10.0,
        vn_m_s=1.5,
        ve_m_s=-0.75,
        vd_m_s=-0.2,
        roll_rad=0.05,
        pitch_rad=-0.08,
        yaw_rad=2.1,
        p_rad_s=0.01,
        q_rad_s=-0.02,
        r_rad_s=0.3,
        lat_e7=473_978_544,
        lon_e7=85_454_983,
        alt_amsl_m=498.0,
        home_lat_e7=473_977_420,
        home_lon_e7=85_455_940,
        home_alt_m=488.0,
        home_ned_m=(0.0, 0.0, 0.0),
        base_mode=mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
        custom_mode=6 << 16,  # PX4 main mode OFFBOARD
        system_status=mavlink.MAV_STATE_ACTIVE,
        landed_state=mavlink.MAV_LANDED_STATE_IN_AIR,
        batt_voltage_v=15.9,
        batt_current_a=18.4,
        batt_remaining_pct=71,
        batt_consumed_mah=612.0,
        batt_energy_j=35_000.0,
        batt_time_remaining_s=540,
        throttle_pct=48,
        drop_rate_comm=3,
        errors_comm=17,
        target=(
            mavlink.MAV_FRAME_LOCAL_NED,
            0b0000_1101_1111_1000,  # velocity + yaw
            (0.0, 0.0, 0.0, 1.5, -0.75, -0.2, 0.0, 0.0, 0.0, 2.1, 0.0),
        ),
    )


def emulator_values() -> dict[tuple[str, str], list]:
    """(message, case) -> the field values the emulator sends in that situation."""
    out: dict[tuple[str, str], list] = {}
    for case, snap in (("flying", _flying_snapshot()), ("on_ground", tm.Snapshot())):
        for d in tm.STREAMS:
            values = d.encode(snap)
            if values is not None:
                out[d.name, case] = values
    traffic = TrafficSpec(0xC0FFEE, ((0.0, 0.0), (100.0, 50.0)), 12.0, down_m=-30.0)
    flavour = Px4Flavour
    out |= {
        # the shapes of EmulatedVehicle's and the emulator's own send() calls
        ("ADSB_VEHICLE", "flying"): traffic.adsb_values(3.0, PX4_SITL_HOME),
        ("COMMAND_ACK", "flying"): [mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 255, 190],
        ("PARAM_VALUE", "flying"): [b"MPC_XY_VEL_MAX", 12.0, mavlink.MAV_PARAM_TYPE_REAL32, 57, 31],
        ("STATUSTEXT", "flying"): [2, b"Arming denied: not in a mode that can arm", 0, 0],
        ("AUTOPILOT_VERSION", "flying"): [
            flavour.capabilities,
            flavour.flight_sw_version,
            0,
            0,
            0,
            list(b"fcdapf\x00\x00"),
            [0] * 8,
            [0] * 8,
            0,
            0,
            0x4644_4150_0000_0000 | SYSID,
            [0] * 18,
        ],
        ("PING", "flying"): [1_700_000_073_250_000, 811, 255, 190],
        ("MISSION_COUNT", "flying"): [255, 190, 0, mavlink.MAV_MISSION_TYPE_FENCE],
        ("MISSION_ACK", "flying"): [255, 190, mavlink.MAV_MISSION_UNSUPPORTED, 0],
        ("MESSAGE_INTERVAL", "flying"): [mavlink.MAVLINK_MSG_ID_ATTITUDE, 10_000],
    }
    return out


EMULATOR_VALUES = emulator_values()


def _cases() -> list:
    params = []
    for name in SENT:
        cls = message_class(name)
        cases = ["filled", "tail_zero", "zeros"]
        if base_field_count(cls) < len(cls.fieldnames):
            cases.insert(1, "no_extensions")
        cases += [c for c in ("flying", "on_ground") if (name, c) in EMULATOR_VALUES]
        params += [pytest.param(name, c, id=f"{name}-{c}") for c in cases]
    return params


def _values(name: str, case: str) -> list:
    if (name, case) in EMULATOR_VALUES:
        return EMULATOR_VALUES[name, case]
    return generated_values(message_class(name), case)


# --- the two implementations --------------------------------------------------------------------
def emulator_frame(name: str, values: list, seq: int, signed: bool) -> bytes:
    p = packer(name)
    signing = None
    if signed:
        signing = SigningState(KEY, link_id=LINK_ID)
        signing.timestamp = SIGN_TIMESTAMP - 1  # the next signature carries SIGN_TIMESTAMP
    return frame_v2(p.msgid, p.crc_extra, p.pack(values), seq, SYSID, COMPID, signing)


def pymavlink_frame(name: str, values: list, seq: int, signed: bool) -> bytes:
    mav = mavlink.MAVLink(None, SYSID, COMPID)
    mav.seq = seq
    if signed:
        mav.signing.secret_key = KEY
        mav.signing.link_id = LINK_ID
        mav.signing.timestamp = SIGN_TIMESTAMP
        mav.signing.sign_outgoing = True
    return message_class(name)(*values).pack(mav)


def _expected(ftype: str, value: Any) -> Any:
    """What pymavlink's decoder gives back for ``value`` sent as MAVLink type ``ftype``."""
    if isinstance(value, bytes):
        return value.rstrip(b"\x00").decode("ascii")
    if isinstance(value, (list, tuple)):
        return [_expected(ftype, v) for v in value]
    if ftype == "float":
        return struct.unpack("<f", struct.pack("<f", value))[0]
    return value


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


# --- tests --------------------------------------------------------------------------------------
def test_sent_messages_are_found_in_the_emulator():
    # the scan must find the one-off sends as well as the telemetry streams
    assert {
        "HEARTBEAT",
        "POSITION_TARGET_LOCAL_NED",
        "STATUSTEXT",
        "COMMAND_ACK",
        "PARAM_VALUE",
        "AUTOPILOT_VERSION",
        "ADSB_VEHICLE",
        "MESSAGE_INTERVAL",
        "MISSION_ACK",
    } <= set(SENT)
    assert all(hasattr(mavlink, f"MAVLINK_MSG_ID_{n}") for n in SENT)
    assert {n for n, _ in EMULATOR_VALUES} <= set(SENT)  # no stale names in the table above


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
@pytest.mark.parametrize(("name", "case"), _cases())
def test_frame_matches_pymavlink(name: str, case: str, signed: bool):
    cls = message_class(name)
    values = _values(name, case)
    seq = zlib.crc32(f"{name}-{case}".encode()) & 0xFF
    ours = emulator_frame(name, values, seq, signed)
    theirs = pymavlink_frame(name, values, seq, signed)
    assert ours.hex() == theirs.hex()

    payload_len = ours[1]
    full_len = cls.unpacker.size
    if case == "zeros":
        assert payload_len == 1
    elif case == "tail_zero":
        assert payload_len < base_wire_size(cls) <= full_len
    elif case == "no_extensions":
        assert payload_len <= base_wire_size(cls) < full_len
    assert len(ours) == codec.HEADER_LEN_V2 + payload_len + codec.CRC_LEN + (
        codec.SIGNATURE_LEN if signed else 0
    )

    rx = mavlink.MAVLink(None)
    rx.robust_parsing = False
    if signed:
        rx.signing.secret_key = KEY  # pymavlink now rejects a bad signature with MAVError
    msg = rx.decode(bytearray(ours))
    assert msg.get_type() == name
    assert (msg.get_srcSystem(), msg.get_srcComponent(), msg.get_seq()) == (SYSID, COMPID, seq)
    assert msg.get_signed() is signed
    if signed:
        assert msg.get_link_id() == LINK_ID
        assert struct.unpack("<Q", ours[-12:-6] + b"\x00\x00")[0] == SIGN_TIMESTAMP
    for fname, ftype, value in zip(cls.fieldnames, cls.fieldtypes, values, strict=True):
        got, want = getattr(msg, fname), _expected(ftype, value)
        assert _same(want, got), f"{name}.{fname}: sent {value!r}, pymavlink decoded {got!r}"

    # and the other way: the emulator's splitter and signature check accept pymavlink's frame
    (frame,) = FrameParser().feed(theirs)
    assert (frame.msgid, frame.sysid, frame.compid, frame.seq) == (cls.id, SYSID, COMPID, seq)
    assert frame.raw == theirs
    if signed:
        assert SigningState(KEY).accept(frame)
        assert frame.link_id == LINK_ID and frame.sig_timestamp == SIGN_TIMESTAMP
