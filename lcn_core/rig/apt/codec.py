"""The Thorlabs APT frame codec, both directions, shared by the KDC101 driver and its emulator.

A frame is 6 header bytes, little-endian: message id (u16), then either two parameter bytes
(a *short* frame) or the data length (u16) with ``0x80`` or-ed into the destination byte (a *long*
frame, the data follows). The host is endpoint 0x01, a K-Cube 0x50. Message layouts follow
docs/apt.md (*The messages used*).
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass

HOST = 0x01
DEVICE = 0x50
LONG_FLAG = 0x80
CHANNEL = 0x01


class MsgId:
    """The message ids a KDC101 needs."""

    HW_DISCONNECT = 0x0002
    HW_REQ_INFO = 0x0005
    HW_GET_INFO = 0x0006
    HW_START_UPDATEMSGS = 0x0011
    HW_STOP_UPDATEMSGS = 0x0012
    HW_NO_FLASH_PROGRAMMING = 0x0018
    HW_RESPONSE = 0x0080
    HW_RICHRESPONSE = 0x0081
    MOD_SET_CHANENABLESTATE = 0x0210
    MOD_REQ_CHANENABLESTATE = 0x0211
    MOD_GET_CHANENABLESTATE = 0x0212
    MOD_IDENTIFY = 0x0223
    HW_SET_KCUBEMMILOCK = 0x0250
    HW_REQ_KCUBEMMILOCK = 0x0251
    HW_GET_KCUBEMMILOCK = 0x0252
    MOT_SET_ENCCOUNTER = 0x0409
    MOT_REQ_ENCCOUNTER = 0x040A
    MOT_GET_ENCCOUNTER = 0x040B
    MOT_SET_POSCOUNTER = 0x0410
    MOT_REQ_POSCOUNTER = 0x0411
    MOT_GET_POSCOUNTER = 0x0412
    MOT_SET_VELPARAMS = 0x0413
    MOT_REQ_VELPARAMS = 0x0414
    MOT_GET_VELPARAMS = 0x0415
    MOT_SET_JOGPARAMS = 0x0416
    MOT_REQ_JOGPARAMS = 0x0417
    MOT_GET_JOGPARAMS = 0x0418
    MOT_SET_LIMSWITCHPARAMS = 0x0423
    MOT_REQ_LIMSWITCHPARAMS = 0x0424
    MOT_GET_LIMSWITCHPARAMS = 0x0425
    MOT_REQ_STATUSBITS = 0x0429
    MOT_GET_STATUSBITS = 0x042A
    MOT_SET_GENMOVEPARAMS = 0x043A
    MOT_REQ_GENMOVEPARAMS = 0x043B
    MOT_GET_GENMOVEPARAMS = 0x043C
    MOT_SET_HOMEPARAMS = 0x0440
    MOT_REQ_HOMEPARAMS = 0x0441
    MOT_GET_HOMEPARAMS = 0x0442
    MOT_MOVE_HOME = 0x0443
    MOT_MOVE_HOMED = 0x0444
    MOT_SET_MOVERELPARAMS = 0x0445
    MOT_REQ_MOVERELPARAMS = 0x0446
    MOT_GET_MOVERELPARAMS = 0x0447
    MOT_MOVE_RELATIVE = 0x0448
    MOT_SET_MOVEABSPARAMS = 0x0450
    MOT_REQ_MOVEABSPARAMS = 0x0451
    MOT_GET_MOVEABSPARAMS = 0x0452
    MOT_MOVE_ABSOLUTE = 0x0453
    MOT_MOVE_VELOCITY = 0x0457
    MOT_MOVE_COMPLETED = 0x0464
    MOT_MOVE_STOP = 0x0465
    MOT_MOVE_STOPPED = 0x0466
    MOT_MOVE_JOG = 0x046A
    MOT_SUSPEND_ENDOFMOVEMSGS = 0x046B
    MOT_RESUME_ENDOFMOVEMSGS = 0x046C
    MOT_REQ_STATUSUPDATE = 0x0480
    MOT_GET_STATUSUPDATE = 0x0481
    MOT_REQ_DCSTATUSUPDATE = 0x0490
    MOT_GET_DCSTATUSUPDATE = 0x0491
    MOT_ACK_DCSTATUSUPDATE = 0x0492
    MOT_SET_DCPIDPARAMS = 0x04A0
    MOT_REQ_DCPIDPARAMS = 0x04A1
    MOT_GET_DCPIDPARAMS = 0x04A2
    MOT_SET_AVMODES = 0x04B3
    MOT_REQ_AVMODES = 0x04B4
    MOT_GET_AVMODES = 0x04B5
    MOT_SET_EEPROMPARAMS = 0x04B9


NAMES = {value: name for name, value in vars(MsgId).items() if name.isupper()}


class StatusBits(enum.IntFlag):
    """Status bits of GET_DCSTATUSUPDATE, MOVE_COMPLETED, MOVE_STOPPED and GET_STATUSBITS
    (docs/apt.md): a flag set, so ``status.bits & StatusBits.HOMED`` reads as what it tests."""

    FWD_HW_LIMIT = 0x00000001
    REV_HW_LIMIT = 0x00000002
    MOVING_FWD = 0x00000010
    MOVING_REV = 0x00000020
    JOGGING_FWD = 0x00000040
    JOGGING_REV = 0x00000080
    MOTOR_CONNECTED = 0x00000100
    HOMING = 0x00000200
    HOMED = 0x00000400
    SETTLED = 0x00002000
    MOTION_ERROR = 0x00004000
    POWER_OK = 0x10000000
    ACTIVE = 0x20000000
    ERROR = 0x40000000
    ENABLED = 0x80000000
    MOVING = MOVING_FWD | MOVING_REV | JOGGING_FWD | JOGGING_REV | HOMING


@dataclass(frozen=True)
class Frame:
    msg_id: int
    param1: int = 0
    param2: int = 0
    data: bytes | None = None  # None: a short frame
    dest: int = DEVICE
    source: int = HOST

    @property
    def name(self) -> str:
        return NAMES.get(self.msg_id, f"0x{self.msg_id:04X}")

    def encode(self) -> bytes:
        if self.data is None:
            return struct.pack("<HBBBB", self.msg_id, self.param1, self.param2, self.dest, self.source)
        return (
            struct.pack("<HHBB", self.msg_id, len(self.data), self.dest | LONG_FLAG, self.source) + self.data
        )

    def reply(self, msg_id: int, param1: int = 0, param2: int = 0, data: bytes | None = None) -> Frame:
        """A frame going back the way this one came."""
        return Frame(msg_id, param1, param2, data, dest=self.source, source=self.dest)


def short(msg_id: int, param1: int = 0, param2: int = 0, to_device: bool = True) -> Frame:
    return Frame(msg_id, param1, param2, None, *(_route(to_device)))


def long(msg_id: int, data: bytes, to_device: bool = True) -> Frame:
    return Frame(msg_id, 0, 0, data, *(_route(to_device)))


def _route(to_device: bool) -> tuple[int, int]:
    return (DEVICE, HOST) if to_device else (HOST, DEVICE)


STATUS_LENGTH = 14  # a DC status (position, velocity, status bits): every status-bearing frame's data
DATA_LENGTHS = {  # the data lengths the reader checks a header against (docs/apt.md, "Line noise")
    MsgId.MOT_GET_DCSTATUSUPDATE: STATUS_LENGTH,
    MsgId.MOT_MOVE_COMPLETED: STATUS_LENGTH,
    MsgId.MOT_MOVE_STOPPED: STATUS_LENGTH,
    MsgId.HW_GET_INFO: 84,
    MsgId.MOT_MOVE_ABSOLUTE: 6,
    MsgId.MOT_MOVE_RELATIVE: 6,
}


class FrameReader:
    """Splits a byte stream into frames; keeps an incomplete frame's bytes for the next feed.

    APT has no checksum and no start byte, so after a flipped bit the reader could read every
    later frame at the wrong offset. It does not: six bytes are taken as a header only if they
    can be one (a known message id, the route from ``sender`` to the other end, and for a long
    frame a length of at most :data:`MAX_DATA` that is its message's, where :data:`DATA_LENGTHS`
    knows it); otherwise the reader passes over one byte and looks again (``skipped`` counts
    them), which finds the next true header within a frame or two (docs/apt.md, "Line noise").
    ``sender`` None takes frames either way (the golden-frame tests)."""

    MAX_DATA = 255  # "currently no datapacket exceeds 255 bytes"

    def __init__(self, sender: int | None = None) -> None:
        self._buffer = bytearray()
        self._routes = {(HOST, DEVICE), (DEVICE, HOST)}  # (dest, source)
        if sender is not None:
            self._routes = {(HOST if sender == DEVICE else DEVICE, sender)}
        self.skipped = 0  # bytes passed over because no header could start at them

    def feed(self, chunk: bytes) -> list[Frame]:
        self._buffer += chunk
        frames = []
        while len(self._buffer) >= 6:
            msg_id, length_or_params, dest, source = struct.unpack_from("<HHBB", self._buffer)
            long = bool(dest & LONG_FLAG)
            if not self._could_be_header(msg_id, length_or_params, dest & ~LONG_FLAG, source, long):
                del self._buffer[0]
                self.skipped += 1
                continue
            if long:
                if len(self._buffer) < 6 + length_or_params:
                    break
                data = bytes(self._buffer[6 : 6 + length_or_params])
                frames.append(Frame(msg_id, 0, 0, data, dest & ~LONG_FLAG, source))
                del self._buffer[: 6 + length_or_params]
            else:
                frames.append(Frame(msg_id, self._buffer[2], self._buffer[3], None, dest, source))
                del self._buffer[:6]
        return frames

    def _could_be_header(self, msg_id: int, length: int, dest: int, source: int, long: bool) -> bool:
        if msg_id not in NAMES or (dest, source) not in self._routes:
            return False
        return not long or (length <= self.MAX_DATA and DATA_LENGTHS.get(msg_id, length) == length)


# -- data packets -------------------------------------------------------------------------------
@dataclass(frozen=True)
class DcStatus:
    """GET_DCSTATUSUPDATE / MOVE_COMPLETED / MOVE_STOPPED payload (14 bytes)."""

    position: int
    velocity: int
    bits: int
    channel: int = CHANNEL

    def pack(self) -> bytes:
        return struct.pack("<HihHI", self.channel, self.position, self.velocity, 0, self.bits)

    @classmethod
    def unpack(cls, data: bytes) -> DcStatus:
        channel, position, velocity, _, bits = struct.unpack("<HihHI", data[:14])
        return cls(position, velocity, bits, channel)

    def has(self, bit: int) -> bool:
        return bool(self.bits & bit)


@dataclass(frozen=True)
class HardwareInfo:
    """HW_GET_INFO payload (84 bytes)."""

    serial: int
    model: str = "KDC101"
    hw_type: int = 16
    firmware: tuple[int, int, int] = (3, 0, 10)
    notes: str = ""
    stage_id: int = 10  # Z812 (bytes 76-77, undocumented; see the reference note)
    hw_version: int = 1
    mod_state: int = 0
    channels: int = 1

    def pack(self) -> bytes:
        minor, interim, major = self.firmware
        head = struct.pack(
            "<I8sH4B48s",
            self.serial,
            self.model.encode(),
            self.hw_type,
            minor,
            interim,
            major,
            0,
            self.notes.encode()[:48],
        )
        reserved = bytes(10) + struct.pack("<H", self.stage_id)
        return head + reserved + struct.pack("<HHH", self.hw_version, self.mod_state, self.channels)

    @classmethod
    def unpack(cls, data: bytes) -> HardwareInfo:
        serial, model, hw_type, minor, interim, major, _, notes = struct.unpack_from("<I8sH4B48s", data)
        (stage_id,) = struct.unpack_from("<H", data, 76)
        hw_version, mod_state, channels = struct.unpack_from("<HHH", data, 78)
        return cls(
            serial,
            model.rstrip(b"\0").decode(errors="replace"),
            hw_type,
            (minor, interim, major),
            notes.rstrip(b"\0").decode(errors="replace"),
            stage_id,
            hw_version,
            mod_state,
            channels,
        )


@dataclass(frozen=True)
class VelocityParams:
    """MOT_SET/GET_VELPARAMS payload (14 bytes), APT units."""

    min_velocity: int
    acceleration: int
    max_velocity: int
    channel: int = CHANNEL

    def pack(self) -> bytes:
        return struct.pack("<Hiii", self.channel, self.min_velocity, self.acceleration, self.max_velocity)

    @classmethod
    def unpack(cls, data: bytes) -> VelocityParams:
        channel, low, acceleration, high = struct.unpack("<Hiii", data[:14])
        return cls(low, acceleration, high, channel)


@dataclass(frozen=True)
class HomeParams:
    """MOT_SET/GET_HOMEPARAMS payload (14 bytes)."""

    direction: int
    limit_switch: int
    velocity: int
    offset: int
    channel: int = CHANNEL

    def pack(self) -> bytes:
        return struct.pack(
            "<HHHii", self.channel, self.direction, self.limit_switch, self.velocity, self.offset
        )

    @classmethod
    def unpack(cls, data: bytes) -> HomeParams:
        channel, direction, limit_switch, velocity, offset = struct.unpack("<HHHii", data[:14])
        return cls(direction, limit_switch, velocity, offset, channel)


@dataclass(frozen=True)
class JogParams:
    """MOT_SET/GET_JOGPARAMS payload (22 bytes)."""

    mode: int  # 1 continuous, 2 single step
    step: int
    min_velocity: int
    acceleration: int
    max_velocity: int
    stop_mode: int  # 1 immediate, 2 profiled
    channel: int = CHANNEL

    def pack(self) -> bytes:
        return struct.pack(
            "<HHiiiiH",
            self.channel,
            self.mode,
            self.step,
            self.min_velocity,
            self.acceleration,
            self.max_velocity,
            self.stop_mode,
        )

    @classmethod
    def unpack(cls, data: bytes) -> JogParams:
        channel, mode, step, low, acceleration, high, stop_mode = struct.unpack("<HHiiiiH", data[:22])
        return cls(mode, step, low, acceleration, high, stop_mode, channel)


@dataclass(frozen=True)
class RichResponse:
    """HW_RICHRESPONSE payload (68 bytes): a device error with the offending message id."""

    msg_ident: int
    code: int
    text: str

    def pack(self) -> bytes:
        return struct.pack("<HH64s", self.msg_ident, self.code, self.text.encode()[:64])

    @classmethod
    def unpack(cls, data: bytes) -> RichResponse:
        msg_ident, code, text = struct.unpack("<HH64s", data[:68])
        return cls(msg_ident, code, text.rstrip(b"\0").decode(errors="replace"))


def channel_and_int(value: int, channel: int = CHANNEL) -> bytes:
    """The 6-byte (chan, s32) payload of moves, position counters and move parameters."""
    return struct.pack("<Hi", channel, value)


def unpack_channel_and_int(data: bytes) -> tuple[int, int]:
    return struct.unpack("<Hi", data[:6])
