"""A KDC101 + Z812 emulator speaking the real APT byte protocol.

:class:`Kdc101Model` is the device: no I/O, time from an injectable clock. It answers the cube's
motor message set (docs/apt.md), not only what our driver sends: every parameter set's SET, REQ
and GET, the short move forms that use MOVEABSPARAMS and MOVERELPARAMS, MOT_MOVE_VELOCITY and the
continuous jog (until a stop or a limit), SUSPEND/RESUME_ENDOFMOVEMSGS, and MOT_SET_EEPROMPARAMS,
whose values survive :meth:`Kdc101Model.power_cycle`. It powers up as a cube does: the channel
enabled, not homed. Unknown messages are ignored, as by the cube. Moves follow a trapezoidal
profile (the Z812's 2.6 mm/s and 4 mm/s^2 at most), homing runs to the reverse limit at the home
velocity (a velocity of 0 never completes, as on the real cube), limit switches stop a move, and
status updates stop after 50 unacknowledged ones. Faults on demand: ``silence``
(nothing answers), ``error_on`` (a HW_RICHRESPONSE instead of the action), ``stall`` (moves never
complete) and ``disconnect`` (the transport closes).

The motion itself is :mod:`lcn_core.rig.apt.motion_profile`; the transports that carry its bytes
(an in-process pyserial port and a TCP server) are :mod:`lcn_core.rig.apt.emulator_transports`.
"""

from __future__ import annotations

import math
import random
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import DcStatus, Frame, MsgId, StatusBits
from lcn_core.rig.apt.motion_profile import MotionProfile, profile_duration
from lcn_core.rig.apt.parameter_sets import ParameterSet, z812_sets
from lcn_core.rig.apt.units import Z812_MAX_ACCELERATION, Z812_MAX_VELOCITY, Z812_TRAVEL_MM, AxisScale

UPDATE_PERIOD_S = 0.1
UNACKED_LIMIT = 50
END_OF_MOVE = (MsgId.MOT_MOVE_COMPLETED, MsgId.MOT_MOVE_STOPPED, MsgId.MOT_MOVE_HOMED)
CORRUPT_EVERY = 3  # with the corrupt fault on, every third frame the cube sends has a bit flipped
CONTINUOUS_JOG = 1  # JogParams.mode: 1 continuous (until a stop), 2 single step


@dataclass
class Kdc101Config:
    serial: int = 27000001
    scale: AxisScale = field(default_factory=AxisScale)
    travel_mm: float = Z812_TRAVEL_MM
    start_mm: float = 3.0  # where the actuator sits at power-up (not homed)
    velocity_mm_s: float = 2.3
    acceleration_mm_s2: float = 1.5
    home_velocity_mm_s: float = 1.0
    forward_limit_bit: int = StatusBits.FWD_HW_LIMIT  # which bit fires at which end is rig-specific
    reverse_limit_bit: int = StatusBits.REV_HW_LIMIT
    noise_seed: int | None = None  # which bits the corrupt fault flips; None: from the serial


class Kdc101Model:
    """The device state machine: ``handle`` a frame, ``advance`` time; both return frames to send."""

    def __init__(
        self, config: Kdc101Config | None = None, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.config = config or Kdc101Config()
        self.clock = clock
        self.position = float(self.config.scale.counts(self.config.start_mm))
        self.plain_sets = {p.set_id: p for p in z812_sets(self.config.scale.counts(self.config.travel_mm))}
        self.eeprom: dict[int, object] = {}  # SET message id -> the values kept over a power cycle
        self.identified = 0
        self.received: list[Frame] = []
        self._handlers = self._handler_table()
        self._power_up()
        # faults
        self.silent = False
        self.stall = False
        self.disconnected = False
        self.corrupt = False  # line noise: one bit of every CORRUPT_EVERY-th frame sent is flipped
        self.corrupted = 0  # frames sent with a flipped bit
        self._sent = 0
        self._noise = random.Random(
            self.config.serial if self.config.noise_seed is None else self.config.noise_seed
        )
        self.errors: dict[int, tuple[int, str]] = {}
        self.injected: list[Frame] = []

    def _power_up(self) -> None:
        """A cube switched on: the channel enabled, not homed, at rest, the EEPROM's parameters
        (else the factory's); the carriage stays where it physically is."""
        scale = self.config.scale
        self.enabled = True
        self.homed = False
        self.motion: MotionProfile | None = None
        self.limit_bits = 0
        self.velocity = scale.velocity_units(self.config.velocity_mm_s)
        self.acceleration = scale.acceleration_units(self.config.acceleration_mm_s2)
        self.home = codec.HomeParams(2, 1, scale.velocity_units(self.config.home_velocity_mm_s), 0)
        self.jog = codec.JogParams(2, scale.counts(0.1), 0, self.acceleration, self.velocity, 2)
        self.values = {set_id: p.factory for set_id, p in self.plain_sets.items()}
        self.mmi_locked = 0
        self.end_of_move_msgs = True
        self.updates = False
        self.unacked = 0
        self.last_update = 0.0
        for set_id, kept in self.eeprom.items():
            self._restore(set_id, kept)

    def power_cycle(self) -> None:
        """Switch the cube off and on again (what MOT_SET_EEPROMPARAMS kept, it keeps)."""
        self.position = self._position_now(self.clock())
        self._power_up()

    # -- faults -----------------------------------------------------------------------------
    def error_on(self, msg_id: int, code: int = 0x0F, text: str = "emulated device error") -> None:
        """Answer the next ``msg_id`` with HW_RICHRESPONSE instead of acting on it."""
        self.errors[msg_id] = (code, text)

    def disconnect(self) -> None:
        self.disconnected = True

    def line_bytes(self, frames: list[Frame]) -> bytes:
        """What reaches the host's line for ``frames``: their bytes, and with the ``corrupt``
        fault on, one bit flipped in every :data:`CORRUPT_EVERY`-th frame (APT frames carry no
        checksum: the host reads a wrong message id, a wrong length or wrong data, docs/apt.md)."""
        out = bytearray()
        for frame in frames:
            encoded = bytearray(frame.encode())
            self._sent += 1
            if self.corrupt and self._sent % CORRUPT_EVERY == 0:
                encoded[self._noise.randrange(len(encoded))] ^= 1 << self._noise.randrange(8)
                self.corrupted += 1
            out += encoded
        return bytes(out)

    def inject(self, frame: Frame) -> None:
        """Send ``frame`` as it is, unasked (a corrupted or malformed frame on the line)."""
        self.injected.append(frame)

    # -- state ------------------------------------------------------------------------------
    def _position_now(self, now: float) -> float:
        return self.position if self.motion is None else self.motion.position_at(now)

    def status_bits(self, now: float) -> int:
        bits = StatusBits.MOTOR_CONNECTED | StatusBits.POWER_OK | self.limit_bits
        if self.enabled:
            bits |= StatusBits.ENABLED
        if self.homed:
            bits |= StatusBits.HOMED
        if self.motion is not None:
            moving_forward = self.motion.end_position >= self.motion.start
            if self.motion.kind == "home":
                bits |= StatusBits.HOMING
            elif self.motion.kind == "jog":
                bits |= StatusBits.JOGGING_FWD if moving_forward else StatusBits.JOGGING_REV
            bits |= (StatusBits.MOVING_FWD if moving_forward else StatusBits.MOVING_REV) | StatusBits.ACTIVE
        else:
            bits |= StatusBits.SETTLED
        return bits

    def dc_status(self, now: float) -> DcStatus:
        velocity = 0 if self.motion is None else self.motion.velocity_at(now)
        scale = self.config.scale
        velocity_units = max(-32768, min(32767, round(scale.velocity_units(scale.mm(velocity)) / 1000)))
        return DcStatus(round(self._position_now(now)), velocity_units, self.status_bits(now))

    # -- frames in --------------------------------------------------------------------------
    def handle(self, frame: Frame) -> list[Frame]:
        if self.silent or self.disconnected:
            return []
        self.received.append(frame)
        now = self.clock()
        if frame.msg_id in self.errors:
            code, text = self.errors.pop(frame.msg_id)
            rich = codec.RichResponse(frame.msg_id, code, text).pack()
            return [frame.reply(MsgId.HW_RICHRESPONSE, data=rich)]
        handler = self._handlers.get(frame.msg_id)
        if handler is None:
            return []  # unknown messages are ignored, as by the cube
        replies = handler(frame, now) or []
        if not self.end_of_move_msgs:  # suspended: no MOVE_COMPLETED, MOVE_STOPPED, MOVE_HOMED
            replies = [r for r in replies if r.msg_id not in END_OF_MOVE]
        return replies

    def _handler_table(self) -> dict[int, Callable[[Frame, float], list[Frame] | None]]:
        """Message id -> what the cube does with it; the plain parameter sets share two handlers."""
        table: dict[int, Callable[[Frame, float], list[Frame] | None]] = {
            MsgId.HW_NO_FLASH_PROGRAMMING: lambda frame, now: None,
            MsgId.HW_START_UPDATEMSGS: self._on_start_updatemsgs,
            MsgId.HW_STOP_UPDATEMSGS: self._on_stop_updatemsgs,
            MsgId.HW_REQ_INFO: self._on_req_info,
            MsgId.MOD_IDENTIFY: self._on_identify,
            MsgId.MOD_SET_CHANENABLESTATE: self._on_set_chanenablestate,
            MsgId.MOD_REQ_CHANENABLESTATE: self._on_req_chanenablestate,
            MsgId.HW_SET_KCUBEMMILOCK: self._on_set_mmilock,
            MsgId.HW_REQ_KCUBEMMILOCK: self._on_req_mmilock,
            MsgId.MOT_REQ_DCSTATUSUPDATE: self._on_req_dcstatusupdate,
            MsgId.MOT_REQ_STATUSUPDATE: self._on_req_statusupdate,
            MsgId.MOT_REQ_STATUSBITS: self._on_req_statusbits,
            MsgId.MOT_REQ_POSCOUNTER: self._on_req_poscounter,
            MsgId.MOT_SET_POSCOUNTER: self._on_set_poscounter,
            MsgId.MOT_REQ_ENCCOUNTER: self._on_req_enccounter,
            MsgId.MOT_SET_ENCCOUNTER: self._on_set_poscounter,  # the DC servo's encoder is its position
            MsgId.MOT_ACK_DCSTATUSUPDATE: self._on_ack_dcstatusupdate,
            MsgId.MOT_SET_VELPARAMS: self._on_set_velparams,
            MsgId.MOT_REQ_VELPARAMS: self._on_req_velparams,
            MsgId.MOT_SET_HOMEPARAMS: self._on_set_homeparams,
            MsgId.MOT_REQ_HOMEPARAMS: self._on_req_homeparams,
            MsgId.MOT_SET_JOGPARAMS: self._on_set_jogparams,
            MsgId.MOT_REQ_JOGPARAMS: self._on_req_jogparams,
            MsgId.MOT_SET_EEPROMPARAMS: self._on_set_eepromparams,
            MsgId.MOT_MOVE_HOME: self._on_move_home,
            MsgId.MOT_MOVE_ABSOLUTE: self._on_move_absolute,
            MsgId.MOT_MOVE_RELATIVE: self._on_move_relative,
            MsgId.MOT_MOVE_JOG: self._on_move_jog,
            MsgId.MOT_MOVE_VELOCITY: self._on_move_velocity,
            MsgId.MOT_MOVE_STOP: self._on_move_stop,
            MsgId.MOT_SUSPEND_ENDOFMOVEMSGS: self._on_suspend_endofmovemsgs,
            MsgId.MOT_RESUME_ENDOFMOVEMSGS: self._on_resume_endofmovemsgs,
        }
        for plain in self.plain_sets.values():
            table[plain.set_id] = self._on_set_plain
            table[plain.req_id] = lambda frame, now, plain=plain: self._on_req_plain(frame, plain)
        return table

    # -- parameter sets ---------------------------------------------------------------------
    def _on_set_plain(self, frame: Frame, now: float) -> list[Frame] | None:
        plain = self.plain_sets[frame.msg_id]
        try:
            self.values[frame.msg_id] = plain.unpack(frame.data)
        except ValueError:
            return None  # a short SET is ignored, as the cube ignores what it cannot read
        return None

    def _on_req_plain(self, frame: Frame, plain: ParameterSet) -> list[Frame]:
        return [frame.reply(plain.get_id, data=plain.pack(self.values[plain.set_id]))]

    def _kept(self, set_id: int) -> object:
        """The values of the set whose SET id is ``set_id``, as MOT_SET_EEPROMPARAMS keeps them."""
        typed = {
            MsgId.MOT_SET_VELPARAMS: (self.velocity, self.acceleration),
            MsgId.MOT_SET_HOMEPARAMS: self.home,
            MsgId.MOT_SET_JOGPARAMS: self.jog,
        }
        return typed[set_id] if set_id in typed else self.values[set_id]

    def _restore(self, set_id: int, kept: object) -> None:
        if set_id == MsgId.MOT_SET_VELPARAMS:
            self.velocity, self.acceleration = kept  # type: ignore[misc]
        elif set_id == MsgId.MOT_SET_HOMEPARAMS:
            self.home = kept  # type: ignore[assignment]
        elif set_id == MsgId.MOT_SET_JOGPARAMS:
            self.jog = kept  # type: ignore[assignment]
        else:
            self.values[set_id] = kept  # type: ignore[assignment]

    def _on_set_eepromparams(self, frame: Frame, now: float) -> None:
        """Keep one parameter set over power cycles: data is the channel and the set's SET id."""
        if not frame.data or len(frame.data) < 4:
            return None
        _, set_id = struct.unpack("<HH", frame.data[:4])
        persistable = {
            *self.plain_sets,
            MsgId.MOT_SET_VELPARAMS,
            MsgId.MOT_SET_HOMEPARAMS,
            MsgId.MOT_SET_JOGPARAMS,
        }
        if set_id in persistable:
            self.eeprom[set_id] = self._kept(set_id)
        return None

    def _on_set_mmilock(self, frame: Frame, now: float) -> None:
        self.mmi_locked = frame.param2

    def _on_req_mmilock(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.HW_GET_KCUBEMMILOCK, codec.CHANNEL, self.mmi_locked)]

    def _on_suspend_endofmovemsgs(self, frame: Frame, now: float) -> None:
        self.end_of_move_msgs = False

    def _on_resume_endofmovemsgs(self, frame: Frame, now: float) -> None:
        self.end_of_move_msgs = True

    def _on_start_updatemsgs(self, frame: Frame, now: float) -> None:
        self.updates, self.unacked, self.last_update = True, 0, now

    def _on_stop_updatemsgs(self, frame: Frame, now: float) -> None:
        self.updates = False

    def _on_req_info(self, frame: Frame, now: float) -> list[Frame]:
        info = codec.HardwareInfo(self.config.serial).pack()
        return [frame.reply(MsgId.HW_GET_INFO, data=info)]

    def _on_identify(self, frame: Frame, now: float) -> None:
        self.identified += 1

    def _on_set_chanenablestate(self, frame: Frame, now: float) -> None:
        self.enabled = frame.param2 == 0x01
        if not self.enabled and self.motion is not None:
            self._halt(now)

    def _on_req_chanenablestate(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.MOD_GET_CHANENABLESTATE, codec.CHANNEL, 0x01 if self.enabled else 0x02)]

    def _on_req_dcstatusupdate(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.MOT_GET_DCSTATUSUPDATE, data=self.dc_status(now).pack())]

    def _on_req_statusupdate(self, frame: Frame, now: float) -> list[Frame]:
        """The stepper-style status (position, encoder count, status bits); the DC one is native."""
        position = round(self._position_now(now))
        data = struct.pack("<HiiI", codec.CHANNEL, position, position, self.status_bits(now))
        return [frame.reply(MsgId.MOT_GET_STATUSUPDATE, data=data)]

    def _on_req_enccounter(self, frame: Frame, now: float) -> list[Frame]:
        position = round(self._position_now(now))
        return [frame.reply(MsgId.MOT_GET_ENCCOUNTER, data=codec.channel_and_int(position))]

    def _on_req_statusbits(self, frame: Frame, now: float) -> list[Frame]:
        data = struct.pack("<HI", codec.CHANNEL, self.status_bits(now))
        return [frame.reply(MsgId.MOT_GET_STATUSBITS, data=data)]

    def _on_req_poscounter(self, frame: Frame, now: float) -> list[Frame]:
        position = round(self._position_now(now))
        return [frame.reply(MsgId.MOT_GET_POSCOUNTER, data=codec.channel_and_int(position))]

    def _on_set_poscounter(self, frame: Frame, now: float) -> None:
        self.position = float(codec.unpack_channel_and_int(frame.data)[1])

    def _on_ack_dcstatusupdate(self, frame: Frame, now: float) -> None:
        self.unacked = 0

    def _on_set_velparams(self, frame: Frame, now: float) -> None:
        params = codec.VelocityParams.unpack(frame.data)
        scale = self.config.scale
        self.velocity = min(params.max_velocity, scale.velocity_units(Z812_MAX_VELOCITY))
        self.acceleration = min(params.acceleration, scale.acceleration_units(Z812_MAX_ACCELERATION))

    def _on_req_velparams(self, frame: Frame, now: float) -> list[Frame]:
        data = codec.VelocityParams(0, self.acceleration, self.velocity).pack()
        return [frame.reply(MsgId.MOT_GET_VELPARAMS, data=data)]

    def _on_set_homeparams(self, frame: Frame, now: float) -> None:
        self.home = codec.HomeParams.unpack(frame.data)

    def _on_req_homeparams(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.MOT_GET_HOMEPARAMS, data=self.home.pack())]

    def _on_set_jogparams(self, frame: Frame, now: float) -> None:
        self.jog = codec.JogParams.unpack(frame.data)

    def _on_req_jogparams(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.MOT_GET_JOGPARAMS, data=self.jog.pack())]

    def _refuse_disabled(self, frame: Frame) -> list[Frame] | None:
        if self.enabled:
            return None
        rich = codec.RichResponse(frame.msg_id, 0x2B, "motor channel is disabled").pack()
        return [frame.reply(MsgId.HW_RICHRESPONSE, data=rich)]

    def _on_move_home(self, frame: Frame, now: float) -> list[Frame] | None:
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        scale = self.config.scale
        self.homed = False
        self._start(
            now, "home", 0.0, velocity_counts=scale.velocity_mm_s(self.home.velocity) * scale.counts_per_mm
        )
        return None

    def _on_move_absolute(self, frame: Frame, now: float) -> list[Frame] | None:
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        # the short form moves to MOVEABSPARAMS' position
        (target,) = (
            (codec.unpack_channel_and_int(frame.data)[1],)
            if frame.data
            else self.values[MsgId.MOT_SET_MOVEABSPARAMS]
        )
        self._start(now, "move", float(target))
        return None

    def _on_move_relative(self, frame: Frame, now: float) -> list[Frame] | None:
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        # the short form moves by MOVERELPARAMS' distance
        (distance,) = (
            (codec.unpack_channel_and_int(frame.data)[1],)
            if frame.data
            else self.values[MsgId.MOT_SET_MOVERELPARAMS]
        )
        self._start(now, "move", self._position_now(now) + distance)
        return None

    def _on_move_jog(self, frame: Frame, now: float) -> list[Frame] | None:
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        sign = 1 if frame.param2 == 1 else -1
        if self.jog.mode == CONTINUOUS_JOG:  # until a stop or a limit, at the jog's velocity
            velocity = (
                self.config.scale.velocity_mm_s(self.jog.max_velocity) * self.config.scale.counts_per_mm
            )
            self._start(now, "jog", sign * math.inf, velocity_counts=velocity)
        else:
            self._start(now, "jog", self._position_now(now) + sign * self.jog.step)
        return None

    def _on_move_velocity(self, frame: Frame, now: float) -> list[Frame] | None:
        """Move at the velocity parameters' speed (p2: 1 forward, 2 reverse) until a stop or a limit."""
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        self._start(now, "velocity", math.inf if frame.param2 == 1 else -math.inf)
        return None

    def _on_move_stop(self, frame: Frame, now: float) -> list[Frame]:
        self._halt(now)
        return [frame.reply(MsgId.MOT_MOVE_STOPPED, data=self.dc_status(now).pack())]

    # -- motion -----------------------------------------------------------------------------
    def _start(self, now: float, kind: str, target: float, velocity_counts: float | None = None) -> None:
        start = self._position_now(now)
        travel = self.config.scale.counts(self.config.travel_mm)
        clamped = min(max(target, 0.0), float(travel))
        self.limit_bits = 0
        scale = self.config.scale
        if velocity_counts is None:
            velocity_counts = scale.velocity_mm_s(self.velocity) * scale.counts_per_mm
        velocity = velocity_counts
        acceleration = scale.acceleration_mm_s2(self.acceleration) * scale.counts_per_mm
        if velocity <= 0:  # a home velocity of 0: the cube sits there "homing" for ever
            duration, peak = math.inf, 0.0
        else:
            duration, peak = profile_duration(clamped - start, velocity, acceleration)
        self.motion = MotionProfile(
            kind, start, clamped, now, duration, peak, acceleration, clamped != target
        )

    def _halt(self, now: float) -> None:
        self.position = self._position_now(now)
        self.motion = None

    def advance(self) -> list[Frame]:
        """Frames the device sends on its own by now: end of move, status updates."""
        if self.silent or self.disconnected:
            return []
        now = self.clock()
        out, self.injected = self.injected, []
        suspended = not self.end_of_move_msgs
        motion = self.motion
        if motion is not None and not self.stall and now >= motion.start_time + motion.duration:
            self.position, self.motion = motion.end_position, None
            status = self.dc_status(now)
            if motion.kind == "home":
                self.position, self.homed = 0.0, True
                out.append(
                    self._unsolicited(
                        Frame(MsgId.MOT_MOVE_HOMED, codec.CHANNEL, 0, None, codec.HOST, codec.DEVICE)
                    )
                )
            elif motion.stopped_by_limit:
                travel = self.config.scale.counts(self.config.travel_mm)
                at_forward = self.position >= travel
                self.limit_bits = (
                    self.config.forward_limit_bit if at_forward else self.config.reverse_limit_bit
                )
                status = self.dc_status(now)
                out.append(
                    self._unsolicited(codec.long(MsgId.MOT_MOVE_STOPPED, status.pack(), to_device=False))
                )
            else:
                out.append(
                    self._unsolicited(codec.long(MsgId.MOT_MOVE_COMPLETED, status.pack(), to_device=False))
                )
        if self.updates and now - self.last_update >= UPDATE_PERIOD_S - 1e-9:
            self.last_update = now
            out.append(
                self._unsolicited(
                    codec.long(MsgId.MOT_GET_DCSTATUSUPDATE, self.dc_status(now).pack(), to_device=False)
                )
            )
        return [
            frame for frame in out if frame is not None and not (suspended and frame.msg_id in END_OF_MOVE)
        ]

    def _unsolicited(self, frame: Frame) -> Frame | None:
        """Status-update-type messages stop after 50 without a keepalive (the documented rule)."""
        if self.unacked >= UNACKED_LIMIT:
            return None
        self.unacked += 1
        return frame

    def position_mm(self) -> float:
        return self.config.scale.mm(self._position_now(self.clock()))
