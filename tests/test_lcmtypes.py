"""The robot's types must hash exactly like the Mini Cheetah's, or the robot drops our commands.

The reference fingerprints are computed here from the Mini Cheetah's field lists
(architecture §2) with LCM's own hash (lcmgen.c: `hash_update`, `lcm_struct_hash`),
independently of our `.lcm` files.
"""

from __future__ import annotations

import struct

from lcmtypes.gamepad_lcmt import gamepad_lcmt
from lcmtypes.state_estimator_lcmt import state_estimator_lcmt

MASK = 0xFFFFFFFFFFFFFFFF


def _signed(v: int) -> int:
    v &= MASK
    return v - (1 << 64) if v >> 63 else v


def _update(v: int, c: int) -> int:
    # lcmgen.c: v = ((v<<8) ^ (v>>55)) + c, on int64_t (arithmetic shift), c a signed char.
    c = c - 256 if c > 127 else c
    return _signed(((v << 8) ^ (v >> 55)) + c)


def _update_str(v: int, s: str) -> int:
    v = _update(v, len(s))
    for ch in s.encode():
        v = _update(v, ch)
    return v


def fingerprint(fields: list[tuple[str, str, list[str]]]) -> bytes:
    """Packed fingerprint of a struct of primitive members (name, type, fixed dims)."""
    v = 0x12345678
    for name, type_, dims in fields:
        v = _update_str(v, name)
        v = _update_str(v, type_)
        v = _update(v, len(dims))
        for size in dims:
            v = _update(v, 0)  # LCM_CONST
            v = _update_str(v, size)
    h = v & MASK
    h = ((h << 1) & MASK) + (h >> 63)  # rotate-left of the recursive hash
    return struct.pack(">Q", h)


_GAMEPAD_BUTTONS = (
    "leftBumper rightBumper leftTriggerButton rightTriggerButton back start a b x y "
    "leftStickButton rightStickButton"
)
GAMEPAD_FIELDS = [
    *((n, "int32_t", []) for n in _GAMEPAD_BUTTONS.split()),
    ("leftTriggerAnalog", "float", []),
    ("rightTriggerAnalog", "float", []),
    ("leftStickAnalog", "float", ["2"]),
    ("rightStickAnalog", "float", ["2"]),
]

STATE_ESTIMATOR_FIELDS = [
    ("p", "float", ["3"]),
    ("vWorld", "float", ["3"]),
    ("vBody", "float", ["3"]),
    ("rpy", "float", ["3"]),
    ("omegaBody", "float", ["3"]),
    ("omegaWorld", "float", ["3"]),
    ("quat", "float", ["4"]),
]


def test_gamepad_fingerprint_matches_mini_cheetah():
    assert gamepad_lcmt._get_packed_fingerprint() == fingerprint(GAMEPAD_FIELDS)


def test_state_estimator_fingerprint_matches_mini_cheetah():
    assert state_estimator_lcmt._get_packed_fingerprint() == fingerprint(STATE_ESTIMATOR_FIELDS)


def test_field_order_matches_design():
    assert list(gamepad_lcmt.__slots__) == [f[0] for f in GAMEPAD_FIELDS]
    assert list(state_estimator_lcmt.__slots__) == [f[0] for f in STATE_ESTIMATOR_FIELDS]


def test_a_changed_field_list_changes_the_fingerprint():
    """The reference hash is sensitive: swapping two fields must change it."""
    swapped = [GAMEPAD_FIELDS[1], GAMEPAD_FIELDS[0], *GAMEPAD_FIELDS[2:]]
    assert fingerprint(swapped) != fingerprint(GAMEPAD_FIELDS)
