"""A KDC101 + Z812 emulator speaking the real APT byte protocol.

:class:`Kdc101Model` is the device: no I/O, time from an injectable clock. Moves follow a
trapezoidal profile (the Z812's 2.6 mm/s and 4 mm/s^2 at most), homing runs to the reverse limit
at the home velocity (a velocity of 0 never completes, as on the real cube), limit switches stop
a move, and status updates stop after 50 unacknowledged ones. Faults on demand: ``silence``
(nothing answers), ``error_on`` (a HW_RICHRESPONSE instead of the action), ``stall`` (moves never
complete) and ``disconnect`` (the transport closes).

The motion itself is :mod:`lcn_core.rig.apt.motion_profile`; the transports that carry its bytes
(an in-process pyserial port and a TCP server) are :mod:`lcn_core.rig.apt.emulator_transports`.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import DcStatus, Frame, MsgId, Status
from lcn_core.rig.apt.motion_profile import MotionProfile, profile_duration
from lcn_core.rig.apt.units import Z812_MAX_ACCELERATION, Z812_MAX_VELOCITY, Z812_TRAVEL_MM, AxisScale

UPDATE_PERIOD_S = 0.1
UNACKED_LIMIT = 50


@dataclass
class Kdc101Config:
    serial: int = 27000001
    scale: AxisScale = field(default_factory=AxisScale)
    travel_mm: float = Z812_TRAVEL_MM
    start_mm: float = 3.0  # where the actuator sits at power-up (not homed)
    velocity_mm_s: float = 2.3
    acceleration_mm_s2: float = 1.5
    home_velocity_mm_s: float = 1.0
    forward_limit_bit: int = Status.FWD_HW_LIMIT  # which bit fires at which end is rig-specific
    reverse_limit_bit: int = Status.REV_HW_LIMIT


class Kdc101Model:
    """The device state machine: ``handle`` a frame, ``advance`` time; both return frames to send."""

    def __init__(
        self, config: Kdc101Config | None = None, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.config = config or Kdc101Config()
        self.clock = clock
        scale = self.config.scale
        self.position = float(scale.counts(self.config.start_mm))
        self.enabled = False
        self.homed = False
        self.motion: MotionProfile | None = None
        self.limit_bits = 0
        self.velocity = scale.velocity_units(self.config.velocity_mm_s)
        self.acceleration = scale.acceleration_units(self.config.acceleration_mm_s2)
        self.home = codec.HomeParams(2, 1, scale.velocity_units(self.config.home_velocity_mm_s), 0)
        self.jog = codec.JogParams(2, scale.counts(0.1), 0, self.acceleration, self.velocity, 2)
        self.updates = False
        self.unacked = 0
        self.last_update = 0.0
        self.identified = 0
        self.received: list[Frame] = []
        # faults
        self.silent = False
        self.stall = False
        self.disconnected = False
        self.errors: dict[int, tuple[int, str]] = {}
        self.injected: list[Frame] = []

    # -- faults -----------------------------------------------------------------------------
    def error_on(self, msg_id: int, code: int = 0x0F, text: str = "emulated device error") -> None:
        """Answer the next ``msg_id`` with HW_RICHRESPONSE instead of acting on it."""
        self.errors[msg_id] = (code, text)

    def disconnect(self) -> None:
        self.disconnected = True

    def inject(self, frame: Frame) -> None:
        """Send ``frame`` as it is, unasked (a corrupted or malformed frame on the line)."""
        self.injected.append(frame)

    # -- state ------------------------------------------------------------------------------
    def _position_now(self, now: float) -> float:
        return self.position if self.motion is None else self.motion.position_at(now)

    def status_bits(self, now: float) -> int:
        bits = Status.MOTOR_CONNECTED | Status.POWER_OK | self.limit_bits
        if self.enabled:
            bits |= Status.ENABLED
        if self.homed:
            bits |= Status.HOMED
        if self.motion is not None:
            moving_forward = self.motion.end_position >= self.motion.start
            if self.motion.kind == "home":
                bits |= Status.HOMING
            elif self.motion.kind == "jog":
                bits |= Status.JOGGING_FWD if moving_forward else Status.JOGGING_REV
            bits |= (Status.MOVING_FWD if moving_forward else Status.MOVING_REV) | Status.ACTIVE
        else:
            bits |= Status.SETTLED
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
        handler = getattr(self, f"_on_{codec.NAMES.get(frame.msg_id, '').lower()}", None)
        if handler is None:
            return []  # unknown messages are ignored, as by the cube
        return handler(frame, now) or []

    def _on_hw_no_flash_programming(self, frame: Frame, now: float) -> None:
        return None

    def _on_hw_start_updatemsgs(self, frame: Frame, now: float) -> None:
        self.updates, self.unacked, self.last_update = True, 0, now

    def _on_hw_stop_updatemsgs(self, frame: Frame, now: float) -> None:
        self.updates = False

    def _on_hw_req_info(self, frame: Frame, now: float) -> list[Frame]:
        info = codec.HardwareInfo(self.config.serial).pack()
        return [frame.reply(MsgId.HW_GET_INFO, data=info)]

    def _on_mod_identify(self, frame: Frame, now: float) -> None:
        self.identified += 1

    def _on_mod_set_chanenablestate(self, frame: Frame, now: float) -> None:
        self.enabled = frame.param2 == 0x01
        if not self.enabled and self.motion is not None:
            self._halt(now)

    def _on_mod_req_chanenablestate(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.MOD_GET_CHANENABLESTATE, codec.CHANNEL, 0x01 if self.enabled else 0x02)]

    def _on_mot_req_dcstatusupdate(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.MOT_GET_DCSTATUSUPDATE, data=self.dc_status(now).pack())]

    def _on_mot_req_statusbits(self, frame: Frame, now: float) -> list[Frame]:
        data = struct.pack("<HI", codec.CHANNEL, self.status_bits(now))
        return [frame.reply(MsgId.MOT_GET_STATUSBITS, data=data)]

    def _on_mot_req_poscounter(self, frame: Frame, now: float) -> list[Frame]:
        position = round(self._position_now(now))
        return [frame.reply(MsgId.MOT_GET_POSCOUNTER, data=codec.channel_and_int(position))]

    def _on_mot_set_poscounter(self, frame: Frame, now: float) -> None:
        self.position = float(codec.unpack_channel_and_int(frame.data)[1])

    def _on_mot_ack_dcstatusupdate(self, frame: Frame, now: float) -> None:
        self.unacked = 0

    def _on_mot_set_velparams(self, frame: Frame, now: float) -> None:
        params = codec.VelocityParams.unpack(frame.data)
        scale = self.config.scale
        self.velocity = min(params.max_velocity, scale.velocity_units(Z812_MAX_VELOCITY))
        self.acceleration = min(params.acceleration, scale.acceleration_units(Z812_MAX_ACCELERATION))

    def _on_mot_req_velparams(self, frame: Frame, now: float) -> list[Frame]:
        data = codec.VelocityParams(0, self.acceleration, self.velocity).pack()
        return [frame.reply(MsgId.MOT_GET_VELPARAMS, data=data)]

    def _on_mot_set_homeparams(self, frame: Frame, now: float) -> None:
        self.home = codec.HomeParams.unpack(frame.data)

    def _on_mot_req_homeparams(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.MOT_GET_HOMEPARAMS, data=self.home.pack())]

    def _on_mot_set_jogparams(self, frame: Frame, now: float) -> None:
        self.jog = codec.JogParams.unpack(frame.data)

    def _on_mot_req_jogparams(self, frame: Frame, now: float) -> list[Frame]:
        return [frame.reply(MsgId.MOT_GET_JOGPARAMS, data=self.jog.pack())]

    def _refuse_disabled(self, frame: Frame) -> list[Frame] | None:
        if self.enabled:
            return None
        rich = codec.RichResponse(frame.msg_id, 0x2B, "motor channel is disabled").pack()
        return [frame.reply(MsgId.HW_RICHRESPONSE, data=rich)]

    def _on_mot_move_home(self, frame: Frame, now: float) -> list[Frame] | None:
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        scale = self.config.scale
        self.homed = False
        self._start(
            now, "home", 0.0, velocity_counts=scale.velocity_mm_s(self.home.velocity) * scale.counts_per_mm
        )
        return None

    def _on_mot_move_absolute(self, frame: Frame, now: float) -> list[Frame] | None:
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        target = codec.unpack_channel_and_int(frame.data)[1] if frame.data else round(self._position_now(now))
        self._start(now, "move", float(target))
        return None

    def _on_mot_move_relative(self, frame: Frame, now: float) -> list[Frame] | None:
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        distance = codec.unpack_channel_and_int(frame.data)[1] if frame.data else 0
        self._start(now, "move", self._position_now(now) + distance)
        return None

    def _on_mot_move_jog(self, frame: Frame, now: float) -> list[Frame] | None:
        refused = self._refuse_disabled(frame)
        if refused:
            return refused
        sign = 1 if frame.param2 == 1 else -1
        self._start(now, "jog", self._position_now(now) + sign * self.jog.step)
        return None

    def _on_mot_move_stop(self, frame: Frame, now: float) -> list[Frame]:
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
        return [frame for frame in out if frame is not None]

    def _unsolicited(self, frame: Frame) -> Frame | None:
        """Status-update-type messages stop after 50 without a keepalive (the documented rule)."""
        if self.unacked >= UNACKED_LIMIT:
            return None
        self.unacked += 1
        return frame

    def position_mm(self) -> float:
        return self.config.scale.mm(self._position_now(self.clock()))
