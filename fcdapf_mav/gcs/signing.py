"""MAVLink 2 signing keys of the ground station: from a file or an environment variable, not argv.

A key is 32 bytes. Its text form is either 64 hexadecimal digits (the key itself) or a
passphrase, turned into the key by SHA-256 as MAVProxy's ``signing setup PASSPHRASE`` does, so
one passphrase signs the same way in MAVProxy, pymavlink scripts and here. The mission names
where the key is (``signing: {key_file: ...}`` or ``{key_env: ...}``, per mission or per
vehicle); the key never appears in a log, an error message or the process arguments.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fcdapf_mav.signing_keys import KEY_LEN, SigningKeyError, key_from_text, load_key


@dataclass(frozen=True)
class Signing:
    """One link's signing: the key, the link id stamped on outgoing frames, where the key came
    from (for messages)."""

    key: bytes = field(repr=False)
    link_id: int = 0
    source: str = ""

    def __post_init__(self) -> None:
        if len(self.key) != KEY_LEN:
            raise SigningKeyError(f"a signing key has {KEY_LEN} bytes, got {len(self.key)}")
        if not 0 <= self.link_id <= 255:
            raise SigningKeyError(f"signing link_id must be 0-255, got {self.link_id}")


__all__ = ["KEY_LEN", "Signing", "SigningKeyError", "key_from_text", "load_key"]
