"""The WingCommand frame (mode, rolling counter, CRC-8), the wing's check of it, and the bridge's wing gate."""

from __future__ import annotations

import can
import pytest

from atlantis_can_bridge.core.dbc import CanCodec
from atlantis_can_bridge.core.errors import FrameEncodeError
from atlantis_can_bridge.core.rudder_frame import CommandCheck, crc8_j1850
from atlantis_can_bridge.core.wing_frame import WING_COMMAND, WingCommandReceiver, WingMode, wing_command_frame
from atlantis_can_bridge.core.wing_gate import WingCommandGate


@pytest.fixture(scope="module")
def codec() -> CanCodec:
    return CanCodec()


def test_the_frame_is_4_bytes_mode_counter_and_crc_over_id_and_bytes_0_to_2(codec):
    frame_id, data = wing_command_frame(codec, mode=WingMode.FEATHER, counter=258)
    assert frame_id == 0x210 == codec.frame_id(WING_COMMAND) and len(data) == 4
    assert data[0] == 1 and data[1] == 2 and data[2] == 0  # counter mod 256
    assert data[3] == crc8_j1850(bytes([0x10, 1, 2, 0]))
    signals = codec.decode(frame_id, data).signals
    assert signals["mode"] == 1 and signals["counter"] == 2 and signals["checksum"] == data[3]


def test_an_unknown_mode_cannot_be_encoded(codec):
    with pytest.raises(FrameEncodeError, match="WingCommand"):
        wing_command_frame(codec, mode=2, counter=0)


def test_the_receiver_accepts_advancing_counters_and_refuses_bad_checksums_and_repeats(codec):
    rx = WingCommandReceiver(codec)
    assert rx.check(*wing_command_frame(codec, mode=0, counter=1)) == (CommandCheck.VALID, WingMode.TRIM)
    assert rx.check(*wing_command_frame(codec, mode=1, counter=2)) == (CommandCheck.VALID, WingMode.FEATHER)
    assert rx.check(*wing_command_frame(codec, mode=1, counter=2))[0] is CommandCheck.REPEATED_COUNTER
    frame_id, data = wing_command_frame(codec, mode=0, counter=3)
    for bit in range(24):  # every single-bit error in bytes 0-2 is caught
        corrupted = bytearray(data)
        corrupted[bit // 8] ^= 1 << (bit % 8)
        assert rx.check(frame_id, bytes(corrupted))[0] in (CommandCheck.BAD_CHECKSUM, CommandCheck.UNDECODABLE)
    assert rx.check(0x200, data)[0] is not CommandCheck.VALID  # the id is in the checksum (and the DLC differs)
    assert rx.check(frame_id, data[:3])[0] is CommandCheck.UNDECODABLE
    assert rx.check(*wing_command_frame(codec, mode=0, counter=9)) == (CommandCheck.VALID, WingMode.TRIM)
    assert rx.accepted == 3 and rx.counter_jumps == 1 and rx.refused_repeated == 1
    assert rx.refused_checksum + rx.refused_undecodable == 24 + 2


def test_a_frame_through_a_real_python_can_bus_is_accepted(codec):
    with can.Bus(interface="virtual", channel="wing_frame_test") as tx, \
            can.Bus(interface="virtual", channel="wing_frame_test") as rx_bus:
        frame_id, data = wing_command_frame(codec, mode=1, counter=7)
        tx.send(can.Message(arbitration_id=frame_id, data=data, is_extended_id=False))
        msg = rx_bus.recv(timeout=2.0)
    assert msg is not None
    assert WingCommandReceiver(codec).check(msg.arbitration_id, bytes(msg.data)) == (CommandCheck.VALID, WingMode.FEATHER)


def test_the_gate_trims_until_told_refuses_bad_commands_and_feathers_on_loss():
    g = WingCommandGate(max_age_s=1.0)
    assert g.mode is WingMode.TRIM and "until told otherwise" in g.reason
    assert g.command(5, stamp_s=10.0, now_s=10.0) is None
    assert g.command(1, stamp_s=8.0, now_s=10.0) is None
    assert g.command(1, stamp_s=12.0, now_s=10.0) is None
    assert dict(g.rejected) == {"unknown_mode": 1, "stale": 1, "from_the_future": 1} and g.mode is WingMode.TRIM
    assert g.command(1, stamp_s=10.0, now_s=10.1, reason="mission end") is WingMode.FEATHER
    assert "mission end" in g.reason
    assert g.command(0, stamp_s=10.2, now_s=10.2) is WingMode.TRIM and g.accepted == 2
    g.command_lost("no valid rudder command for 5.00 s")
    assert g.mode is WingMode.FEATHER and g.reason == "feathered on command loss: no valid rudder command for 5.00 s"
    assert g.command(0, stamp_s=10.3, now_s=10.3) is WingMode.FEATHER  # a TRIM does not undo the loss
    g.command_back()
    assert g.mode is WingMode.TRIM


def test_the_gate_refuses_a_bad_age_limit():
    with pytest.raises(ValueError, match="max_age_s must be positive"):
        WingCommandGate(max_age_s=0.0)
