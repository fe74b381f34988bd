"""MAVLink 2 signing keys, read from a file or an environment variable, never from argv.

A key is 32 bytes. Its text form is either 64 hexadecimal digits (the key itself) or a
passphrase, turned into the key by SHA-256 as MAVProxy's ``signing setup PASSPHRASE`` does, so
one passphrase signs the same way in MAVProxy, pymavlink scripts, the ground station and the
emulator. A key on the command line would be readable by every user of the machine (``ps``,
``/proc/PID/cmdline``) and end up in shell histories; the key never appears in a log or an error
message either. Shared by the ground station (``gcs.signing``) and ``fcdapf-sitl``.
"""

from __future__ import annotations

import hashlib
import os
import re
from pathlib import Path

KEY_LEN = 32
_HEX_KEY = re.compile(r"^[0-9a-fA-F]{64}$")


class SigningKeyError(ValueError):
    """A signing key cannot be read; says from where and what was expected (never the key)."""


def key_from_text(text: str) -> bytes:
    """64 hex digits -> those 32 bytes; anything else -> SHA-256 of the passphrase."""
    t = text.strip()
    if not t:
        raise SigningKeyError("an empty signing key (expected 64 hex digits or a passphrase)")
    if _HEX_KEY.match(t):
        return bytes.fromhex(t)
    return hashlib.sha256(t.encode()).digest()


def load_key(
    key_file: str | None = None, key_env: str | None = None, base_dir: Path | None = None
) -> tuple[bytes, str]:
    """Read the key from ``key_file`` (relative to ``base_dir``) or the variable ``key_env``.

    Returns:
        (key, where) - ``where`` names the file or variable, for messages.

    Raises:
        SigningKeyError: neither given, both given, the file is missing or unreadable, the
            variable unset.
    """
    if (key_file is None) == (key_env is None):
        raise SigningKeyError("give exactly one of signing.key_file and signing.key_env")
    if key_env is not None:
        value = os.environ.get(key_env)
        if value is None:
            raise SigningKeyError(
                f"environment variable {key_env} is not set (expected the signing key: 64 hex "
                "digits or a passphrase)"
            )
        return key_from_text(value), f"environment variable {key_env}"
    p = Path(key_file)  # type: ignore[arg-type]
    if not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"cannot read signing key file {p}: {exc.strerror or exc}") from exc
    if len(data) == KEY_LEN and not _HEX_KEY.match(data.decode("latin-1")):
        return bytes(data), f"file {p}"
    try:
        text = data.decode()
    except UnicodeDecodeError:
        raise SigningKeyError(
            f"signing key file {p}: expected 32 raw bytes, 64 hex digits or a passphrase"
        ) from None
    return key_from_text(text), f"file {p}"
