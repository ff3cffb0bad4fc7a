"""The KDC101 emulator answers the cube's documented motor message set, as a third-party APT
driver meets it: raw frames over the emulator's TCP port, nothing of our driver in between."""

from __future__ import annotations

import socket
import struct
import time

import pytest

from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import CHANNEL, Frame, FrameReader, MsgId, StatusBits
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.apt.emulator_transports import Kdc101TcpServer
from lcn_core.rig.apt.units import AxisScale
from tests.waiting import HANG_S

SCALE = AxisScale()


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class RawClient:
    """A host that speaks bytes: send a frame, wait for a frame of an id (others are kept)."""

    def __init__(self, url: str) -> None:
        host, port = url.removeprefix("socket://").rsplit(":", 1)
        self.socket = socket.create_connection((host, int(port)), timeout=HANG_S)
        self.reader, self.seen = FrameReader(), []

    def send(self, frame: Frame) -> None:
        """Send ``frame`` and know it was handled (a request answered after it), so that moving
        the injected clock on afterwards never races the emulator reading it."""
        self.socket.sendall(frame.encode())
        time.sleep(0.005)  # the cube's pace between commands
        if frame.msg_id != MsgId.MOD_REQ_CHANENABLESTATE:
            self.socket.sendall(codec.short(MsgId.MOD_REQ_CHANENABLESTATE, CHANNEL).encode())
            self.expect(MsgId.MOD_GET_CHANENABLESTATE)

    def expect(self, msg_id: int, timeout: float = HANG_S) -> Frame:
        deadline = time.monotonic() + timeout
        while True:
            for index, frame in enumerate(self.seen):
                if frame.msg_id == msg_id:
                    return self.seen.pop(index)
            if time.monotonic() > deadline:
                raise AssertionError(f"no {codec.NAMES.get(msg_id, hex(msg_id))} within {timeout:g} s")
            self.socket.settimeout(0.05)
            try:
                chunk = self.socket.recv(4096)
            except TimeoutError:
                continue
            self.seen += self.reader.feed(chunk)

    def ask(self, req: int, get: int, param1: int = CHANNEL) -> Frame:
        self.socket.sendall(codec.short(req, param1).encode())
        return self.expect(get)

    def silent_for(self, seconds: float, msg_id: int) -> bool:
        try:
            frame = self.expect(msg_id, timeout=seconds)
        except AssertionError:
            return True
        self.seen.insert(0, frame)
        return False

    def close(self) -> None:
        self.socket.close()


@pytest.fixture
def cube():
    clock = FakeClock()
    model = Kdc101Model(Kdc101Config(serial=27000321, start_mm=3.0), clock=clock)
    server = Kdc101TcpServer(model).start()
    client = RawClient(server.url)
    yield model, client, clock
    client.close()
    server.close()


def position_mm(frame: Frame) -> float:
    return SCALE.mm(codec.DcStatus.unpack(frame.data).position)


def test_a_cube_powers_up_enabled_and_homes_without_being_enabled_first(cube):
    """A third-party driver homes real cubes without enabling the channel; the emulator refused."""
    model, host, clock = cube
    state = host.ask(MsgId.MOD_REQ_CHANENABLESTATE, MsgId.MOD_GET_CHANENABLESTATE)
    assert state.param2 == 0x01
    status = codec.DcStatus.unpack(host.ask(MsgId.MOT_REQ_DCSTATUSUPDATE, MsgId.MOT_GET_DCSTATUSUPDATE).data)
    assert status.bits & StatusBits.ENABLED and not status.bits & StatusBits.HOMED
    host.send(codec.short(MsgId.MOT_MOVE_HOME, CHANNEL))
    clock.now += 60
    host.expect(MsgId.MOT_MOVE_HOMED)
    assert model.homed and model.position_mm() == pytest.approx(0.0)


@pytest.mark.parametrize(
    "name, fields, new",
    [
        ("LIMSWITCHPARAMS", "HHIIH", (3, 3, 100_000, 5, 2)),
        ("GENMOVEPARAMS", "i", (1728,)),
        ("MOVERELPARAMS", "i", (34555,)),
        ("MOVEABSPARAMS", "i", (69110,)),
        ("DCPIDPARAMS", "IIIIH", (500, 200, 1000, 180, 0x0F)),
        ("AVMODES", "H", (0x01,)),
    ],
)
def test_every_parameter_set_answers_and_keeps_what_is_set(cube, name, fields, new):
    """MOT_REQ_LIMSWITCHPARAMS and MOT_REQ_GENMOVEPARAMS got no answer: a client timed out."""
    _, host, _ = cube
    set_id, req_id, get_id = (getattr(MsgId, f"MOT_{verb}_{name}") for verb in ("SET", "REQ", "GET"))
    size = struct.calcsize("<H" + fields)
    factory = host.ask(req_id, get_id)
    assert len(factory.data) == size and struct.unpack("<H", factory.data[:2])[0] == CHANNEL
    host.send(codec.long(set_id, struct.pack("<H" + fields, CHANNEL, *new)))
    assert struct.unpack("<H" + fields, host.ask(req_id, get_id).data)[1:] == new


def test_the_kcube_lock_and_the_other_status_messages(cube):
    _, host, _ = cube
    host.send(codec.short(MsgId.HW_SET_KCUBEMMILOCK, CHANNEL, 1))
    assert host.ask(MsgId.HW_REQ_KCUBEMMILOCK, MsgId.HW_GET_KCUBEMMILOCK).param2 == 1
    _, position, encoder, bits = struct.unpack(
        "<HiiI", host.ask(MsgId.MOT_REQ_STATUSUPDATE, MsgId.MOT_GET_STATUSUPDATE).data
    )
    assert position == encoder == SCALE.counts(3.0) and bits & StatusBits.ENABLED
    assert codec.unpack_channel_and_int(host.ask(MsgId.MOT_REQ_ENCCOUNTER, MsgId.MOT_GET_ENCCOUNTER).data)[
        1
    ] == (SCALE.counts(3.0))


def test_the_short_move_forms_use_their_parameter_sets(cube):
    _, host, clock = cube
    host.send(codec.long(MsgId.MOT_SET_MOVEABSPARAMS, codec.channel_and_int(SCALE.counts(5.0))))
    host.send(codec.short(MsgId.MOT_MOVE_ABSOLUTE, CHANNEL))
    clock.now += 30
    assert position_mm(host.expect(MsgId.MOT_MOVE_COMPLETED)) == pytest.approx(5.0, abs=1e-4)
    host.send(codec.long(MsgId.MOT_SET_MOVERELPARAMS, codec.channel_and_int(-SCALE.counts(1.5))))
    host.send(codec.short(MsgId.MOT_MOVE_RELATIVE, CHANNEL))
    clock.now += 30
    assert position_mm(host.expect(MsgId.MOT_MOVE_COMPLETED)) == pytest.approx(3.5, abs=1e-4)


def test_move_velocity_runs_until_a_stop_or_a_limit(cube):
    """MOT_MOVE_VELOCITY was ignored: a continuous jog did nothing."""
    model, host, clock = cube
    host.send(codec.short(MsgId.MOT_MOVE_VELOCITY, CHANNEL, 1))  # forward
    clock.now += 1.0
    moving = codec.DcStatus.unpack(host.ask(MsgId.MOT_REQ_DCSTATUSUPDATE, MsgId.MOT_GET_DCSTATUSUPDATE).data)
    assert moving.bits & StatusBits.MOVING_FWD and SCALE.mm(moving.position) > 3.2
    host.send(codec.short(MsgId.MOT_MOVE_STOP, CHANNEL, 1))
    stopped = position_mm(host.expect(MsgId.MOT_MOVE_STOPPED))
    clock.now += 5.0
    assert model.position_mm() == pytest.approx(stopped, abs=1e-4) and 3.2 < stopped < 12.0

    host.send(codec.short(MsgId.MOT_MOVE_VELOCITY, CHANNEL, 2))  # reverse, and nobody stops it
    clock.now += 60
    at_limit = codec.DcStatus.unpack(host.expect(MsgId.MOT_MOVE_STOPPED).data)
    assert SCALE.mm(at_limit.position) == pytest.approx(0.0) and at_limit.bits & StatusBits.REV_HW_LIMIT


def test_a_continuous_jog_runs_until_stopped(cube):
    model, host, clock = cube
    jog = codec.JogParams(1, SCALE.counts(0.1), 0, model.acceleration, SCALE.velocity_units(1.0), 2)
    host.send(codec.long(MsgId.MOT_SET_JOGPARAMS, jog.pack()))
    host.send(codec.short(MsgId.MOT_MOVE_JOG, CHANNEL, 1))
    clock.now += 2.0
    bits = codec.DcStatus.unpack(
        host.ask(MsgId.MOT_REQ_DCSTATUSUPDATE, MsgId.MOT_GET_DCSTATUSUPDATE).data
    ).bits
    assert bits & StatusBits.JOGGING_FWD and model.position_mm() > 3.0 + 0.1  # past one step
    host.send(codec.short(MsgId.MOT_MOVE_STOP, CHANNEL, 1))
    host.expect(MsgId.MOT_MOVE_STOPPED)


def test_end_of_move_messages_can_be_suspended_and_resumed(cube):
    model, host, clock = cube
    host.send(codec.short(MsgId.MOT_SUSPEND_ENDOFMOVEMSGS))
    host.send(codec.long(MsgId.MOT_MOVE_ABSOLUTE, codec.channel_and_int(SCALE.counts(4.0))))
    clock.now += 30
    assert host.silent_for(0.5, MsgId.MOT_MOVE_COMPLETED) and model.position_mm() == pytest.approx(
        4.0, abs=1e-4
    )
    host.send(codec.short(MsgId.MOT_RESUME_ENDOFMOVEMSGS))
    host.send(codec.long(MsgId.MOT_MOVE_ABSOLUTE, codec.channel_and_int(SCALE.counts(2.0))))
    clock.now += 30
    assert position_mm(host.expect(MsgId.MOT_MOVE_COMPLETED)) == pytest.approx(2.0, abs=1e-4)


def test_eeprom_keeps_a_parameter_set_over_a_power_cycle(cube):
    model, host, _ = cube
    velocity = codec.VelocityParams(0, SCALE.acceleration_units(2.0), SCALE.velocity_units(1.2))
    host.send(codec.long(MsgId.MOT_SET_VELPARAMS, velocity.pack()))
    host.send(codec.long(MsgId.MOT_SET_GENMOVEPARAMS, codec.channel_and_int(999)))
    host.send(codec.long(MsgId.MOT_SET_EEPROMPARAMS, struct.pack("<HH", CHANNEL, MsgId.MOT_SET_VELPARAMS)))
    host.send(
        codec.long(MsgId.MOT_SET_EEPROMPARAMS, struct.pack("<HH", CHANNEL, MsgId.MOT_SET_GENMOVEPARAMS))
    )
    host.send(codec.long(MsgId.MOT_SET_MOVERELPARAMS, codec.channel_and_int(777)))  # not kept
    model.power_cycle()
    kept = codec.VelocityParams.unpack(host.ask(MsgId.MOT_REQ_VELPARAMS, MsgId.MOT_GET_VELPARAMS).data)
    assert (kept.acceleration, kept.max_velocity) == (velocity.acceleration, velocity.max_velocity)
    assert (
        codec.unpack_channel_and_int(host.ask(MsgId.MOT_REQ_GENMOVEPARAMS, MsgId.MOT_GET_GENMOVEPARAMS).data)[
            1
        ]
        == 999
    )
    assert (
        codec.unpack_channel_and_int(host.ask(MsgId.MOT_REQ_MOVERELPARAMS, MsgId.MOT_GET_MOVERELPARAMS).data)[
            1
        ]
        == 0
    )
    assert not model.homed and model.enabled  # and the rest as at power-up


def test_unknown_messages_are_ignored_as_by_the_cube(cube):
    _, host, _ = cube
    host.send(codec.short(0x0999, CHANNEL))
    host.send(codec.long(0x0998, b"\x01\x00\x02\x00"))
    assert host.ask(MsgId.HW_REQ_INFO, MsgId.HW_GET_INFO).data[4:10] == b"KDC101"
