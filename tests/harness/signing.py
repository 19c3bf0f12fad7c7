"""Signing helpers: the test passphrase, a signing framer, a signed PARAM_SET."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from asr_autopilot.io.signing import signing_timestamp

PASSPHRASE = "tank-test-passphrase"


def framer(
    secret: bytes | None, timestamp: int | None = None, link_id: int = 3
) -> mavlink2.MAVLink:
    """A pymavlink encoder as a ground station's (system 255), signing with ``secret``."""
    mav = mavlink2.MAVLink(None, srcSystem=255, srcComponent=190)
    if secret is not None:
        mav.signing.secret_key = secret
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = signing_timestamp() if timestamp is None else timestamp
    return mav


def param_set(mav: mavlink2.MAVLink, value: float) -> bytes:
    msg = mav.param_set_encode(1, 1, b"TRK_PATH", value, 9)
    return bytes(msg.pack(mav))
