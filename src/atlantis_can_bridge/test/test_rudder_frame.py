"""The RudderCommand frame: CRC-8 SAE J1850, the frame the bridge builds, and the actuator's check of it."""

from __future__ import annotations

import math
import subprocess
import sys

import can
import numpy as np
import pytest

from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.errors import FrameEncodeError
from atlantis_can_bridge.core.rudder_frame import (
    RUDDER_COMMAND,
    CommandCheck,
    RudderCommandReceiver,
    crc8_j1850,
    rudder_command_frame,
    stamp_ms,
)


@pytest.fixture(scope="module")
def codec() -> CanCodec:
    return CanCodec()


def crc8_bitwise(data: bytes) -> int:
    """CRC-8 SAE J1850 bit by bit, MSB first, straight from its definition (poly 0x1D, init 0xFF, xorout 0xFF)."""
    crc = 0xFF
    for byte in data:
        for bit in range(7, -1, -1):
            feedback = ((crc >> 7) & 1) ^ ((byte >> bit) & 1)
            crc = ((crc << 1) & 0xFF) ^ (0x1D if feedback else 0)
    return crc ^ 0xFF


def frame(codec, **kw) -> tuple[int, bytes]:
    values = {"rudder_rate_rad_s": 0.1, "mode": 0, "counter": 1, "measurement_stamp_ns": 1_000_000_000, **kw}
    return rudder_command_frame(codec, **values)


# --- CRC-8 ------------------------------------------------------------------


def test_crc8_known_answers():
    assert crc8_j1850(b"123456789") == 0x4B  # the catalogued check value of CRC-8/SAE-J1850
    assert crc8_j1850(b"") == 0x00  # init 0xFF xor xorout 0xFF
    # AUTOSAR CRC specification (SWS_Crc, CRC8 SAE J1850 examples)
    assert crc8_j1850(bytes([0x00, 0x00, 0x00, 0x00])) == 0x59
    assert crc8_j1850(bytes([0xF2, 0x01, 0x83])) == 0x37
    assert crc8_j1850(bytes([0x0F, 0xAA, 0x00, 0x55])) == 0x79
    assert crc8_j1850(bytes([0x00, 0xFF, 0x55, 0x11])) == 0xB8
    assert crc8_j1850(bytes([0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF])) == 0xCB
    assert crc8_j1850(bytes([0x92, 0x6B, 0x55])) == 0x8C
    assert crc8_j1850(bytes([0xFF, 0xFF, 0xFF, 0xFF])) == 0x74


def test_crc8_table_agrees_with_the_bitwise_definition_on_random_data():
    rng = np.random.default_rng(1850)
    for _ in range(500):
        data = rng.integers(0, 256, size=int(rng.integers(0, 16)), dtype=np.uint8).tobytes()
        assert crc8_j1850(data) == crc8_bitwise(data)


def test_crc8_detects_every_single_bit_error_in_a_frame():
    data = bytes([0x00, 0x12, 0x34, 0x00, 0x05, 0xE8, 0x03, 0x00])
    good = crc8_j1850(data)
    for i in range(len(data) * 8):
        flipped = bytearray(data)
        flipped[i // 8] ^= 1 << (i % 8)
        assert crc8_j1850(bytes(flipped)) != good


# --- the frame the bridge sends -------------------------------------------


def test_stamp_ms_is_the_measurement_time_in_ms_modulo_65536():
    assert stamp_ms(0) == 0
    assert stamp_ms(1_234_999_999) == 1234  # truncated to the ms
    assert stamp_ms(65_536_123_000_000) == 123
    assert stamp_ms(65_535 * 1_000_000) == 65_535


def test_rudder_command_frame_carries_rate_mode_counter_stamp_and_its_checksum(codec):
    frame_id, data = frame(codec, rudder_rate_rad_s=-0.25, mode=2, counter=300, measurement_stamp_ns=70_000_456_000_000)
    assert frame_id == codec.frame_id(RUDDER_COMMAND) == 0x200 and len(data) == 8
    signals = codec.decode(frame_id, data).signals
    assert signals["rudder_rate_rad_s"] == pytest.approx(-0.25, abs=1e-4)
    assert (signals["mode"], signals["counter"], signals["stamp_ms"]) == (2, 300 % 256, (70_000_456 % 65536))
    assert data[7] == crc8_bitwise(bytes([0x00]) + data[:7])  # over the id's low byte and bytes 0-6
    assert signals["checksum"] == data[7]


@pytest.mark.parametrize("kw, match", [
    ({"rudder_rate_rad_s": 1.0}, "RudderCommand: cannot encode"),
    ({"rudder_rate_rad_s": math.nan}, "RudderCommand.rudder_rate_rad_s must be finite; found nan"),
    ({"mode": 4}, "RudderCommand: cannot encode"),  # modes 0-3 (3: MODE_SAFE)
])
def test_rudder_command_frame_refuses_bad_values(codec, kw, match):
    with pytest.raises(FrameEncodeError, match=match):
        frame(codec, **kw)


# --- the actuator's check ---------------------------------------------------


def test_the_receiver_accepts_consecutive_frames_and_decodes_them(codec):
    rx = RudderCommandReceiver(codec)
    for counter in (254, 255, 0, 1):  # the counter wraps mod 256: not a jump
        verdict, signals = rx.check(*frame(codec, counter=counter, rudder_rate_rad_s=0.01 * (counter % 10)))
        assert verdict is CommandCheck.VALID and signals["counter"] == counter
    assert (rx.accepted, rx.counter_jumps, rx.last_counter) == (4, 0, 1)


def test_a_bad_checksum_is_refused_and_does_not_advance_the_counter(codec):
    rx = RudderCommandReceiver(codec)
    frame_id, data = frame(codec, counter=5)
    corrupted = bytearray(data)
    corrupted[0] ^= 0x01  # one bit of the rate
    assert rx.check(frame_id, bytes(corrupted)) == (CommandCheck.BAD_CHECKSUM, {})
    wrong_sum = data[:7] + bytes([data[7] ^ 0x80])
    assert rx.check(frame_id, wrong_sum) == (CommandCheck.BAD_CHECKSUM, {})
    assert rx.refused_checksum == 2 and rx.last_counter == -1
    assert rx.check(frame_id, data)[0] is CommandCheck.VALID  # the same counter, now with a right checksum


def test_a_checksum_made_without_the_frame_id_is_refused(codec):
    rx = RudderCommandReceiver(codec)
    frame_id, data = frame(codec)
    without_id = data[:7] + bytes([crc8_j1850(data[:7])])
    assert rx.check(frame_id, without_id)[0] is CommandCheck.BAD_CHECKSUM


def test_a_repeated_counter_is_refused_and_a_jump_is_accepted_and_counted(codec):
    rx = RudderCommandReceiver(codec)
    assert rx.check(*frame(codec, counter=10))[0] is CommandCheck.VALID
    assert rx.check(*frame(codec, counter=10, rudder_rate_rad_s=0.2))[0] is CommandCheck.REPEATED_COUNTER
    assert rx.refused_repeated == 1
    verdict, signals = rx.check(*frame(codec, counter=13, rudder_rate_rad_s=0.2))  # two frames lost on the bus
    assert verdict is CommandCheck.VALID and signals["rudder_rate_rad_s"] == pytest.approx(0.2, abs=1e-4)
    assert (rx.counter_jumps, rx.accepted, rx.last_counter) == (1, 2, 13)


@pytest.mark.parametrize("data", [
    b"",
    bytes(7),  # the 4-byte frame of the old DBC, or any short one
    bytes(9),
    bytes([0xFF, 0x7F, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00]),  # rate 3.28 rad/s, beyond the DBC's range
    bytes([0x00, 0x00, 0x09, 0x00, 0x00, 0x00, 0x00, 0x00]),  # mode 9
], ids=["empty", "short", "long", "rate-out-of-range", "unknown-mode"])
def test_undecodable_frames_are_refused_and_counted(codec, data):
    rx = RudderCommandReceiver(codec)
    assert rx.check(codec.frame_id(RUDDER_COMMAND), data) == (CommandCheck.UNDECODABLE, {})
    assert rx.refused_undecodable == 1 and rx.accepted == 0


def test_a_frame_through_a_real_python_can_bus_is_accepted(codec):
    rx = RudderCommandReceiver(codec)
    frame_id, data = frame(codec, counter=42, measurement_stamp_ns=123_456_000_000)
    with can.Bus(interface="virtual", channel="rudder-frame-test", receive_own_messages=True) as bus:
        bus.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        received = bus.recv(timeout=1.0)
    assert received is not None
    verdict, signals = rx.check(received.arbitration_id, bytes(received.data))
    assert verdict is CommandCheck.VALID and signals["stamp_ms"] == 123_456 % 65536


def test_corrupted_frames_are_never_accepted_unless_their_checksum_is_right(codec):
    rng = np.random.default_rng(7)
    rx = RudderCommandReceiver(codec)
    for k in range(3000):
        frame_id, data = frame(codec, counter=k, rudder_rate_rad_s=float(rng.uniform(-0.43, 0.43)),
                               mode=int(rng.integers(0, 3)), measurement_stamp_ns=int(rng.integers(0, 10**12)))
        corrupted = bytearray(data)
        for _ in range(int(rng.integers(1, 4))):  # one to three random bit errors anywhere in the 8 bytes
            bit = int(rng.integers(0, 64))
            corrupted[bit // 8] ^= 1 << (bit % 8)
        verdict, _ = rx.check(frame_id, bytes(corrupted))
        assert verdict is not CommandCheck.VALID or corrupted[7] == crc8_bitwise(bytes([0x00]) + bytes(corrupted[:7]))
    assert rx.accepted <= 30  # at most the ~1/256 the CRC lets through, with margin
    assert rx.refused_checksum > 2000
    assert rx.accepted + rx.refused_checksum + rx.refused_repeated + rx.refused_undecodable == 3000


def test_the_frame_core_does_not_import_rclpy():
    code = "import sys, atlantis_can_bridge.core.rudder_frame; print('rclpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
