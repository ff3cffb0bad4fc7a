"""A Thorlabs KDC101 K-Cube (with a Z812 actuator) over pyserial, in mm.

One reader thread owns the port's reads: it routes replies to the request waiting for them and
unsolicited end-of-move frames to the move in progress, and turns HW_RICHRESPONSE into a
:class:`DeviceError` with the device's code and text. Writes are serialised and paced (3 ms). A
keepalive (ACK_DCSTATUSUPDATE) goes out once a second. Every wait has a timeout; a move that times
out is stopped and raised. Soft travel limits are checked before anything is sent. A port error
marks the device disconnected and fails every waiter with :class:`Disconnected`.

Start-up follows the reference note (section 1): purge, RTS, HW_NO_FLASH_PROGRAMMING,
HW_STOP_UPDATEMSGS, HW_REQ_INFO (model and serial number checked), then status. It never homes
on its own.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from typing import Any

import serial

from lcn_core.errors import ConfigError
from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import DcStatus, Frame, FrameReader, MsgId, StatusBits
from lcn_core.rig.apt.motion import AxisStatus, DeviceError, Motion
from lcn_core.rig.apt.units import Z812_MAX_ACCELERATION, Z812_MAX_VELOCITY, Z812_TRAVEL_MM, AxisScale
from lcn_core.rig.apt.usb_ports import find_port
from lcn_core.rig.errors import Disconnected, RigError, RigTimeout
from lcn_core.rig.transport import open_serial

log = logging.getLogger("lcn.rig.kdc101")

PACE_S = 0.003
# how far beyond its travel a cube may report itself: a little once homed; a whole travel before
# (an unhomed cube counts from where it was switched on)
HOMED_SLACK_MM = 0.5


class Kdc101:
    def __init__(
        self,
        port: str | Any,
        *,
        name: str = "axis",
        expected_serial: int | None = None,
        scale: AxisScale | None = None,
        travel_mm: tuple[float, float] = (0.0, Z812_TRAVEL_MM),
        timeout_s: float = 2.0,
        move_timeout_s: float = 30.0,
        keepalive_s: float = 1.0,
    ) -> None:
        self.name = name
        self.expected_serial = expected_serial
        self.scale = scale or AxisScale()
        self.travel_mm = travel_mm
        self.timeout_s = timeout_s
        self.move_timeout_s = move_timeout_s
        self.keepalive_s = keepalive_s
        self._port_spec = port
        self.port: Any = None
        self.info: codec.HardwareInfo | None = None
        self.last_status: DcStatus | None = None
        self.disconnected: BaseException | None = None
        self.bad_frames = 0  # frames skipped because their data could not be read
        self.skipped_bytes = 0  # bytes the reader passed over out of step (a noisy line)
        self._write_lock = threading.Lock()
        self._request_lock = threading.Lock()
        self._waiting: tuple[int, threading.Event, list] | None = None
        self._stop_waiters: list[threading.Event] = []  # stop() waits here, not on the request lock
        # each MOT_MOVE_STOP sent and not yet answered: the serial of the newest motion when it
        # was sent (a late answer must not end a motion begun after its stop)
        self._stops_unanswered: list[int] = []
        self._motion_serial = 0
        self._stop_lock = threading.Lock()
        self._motion: Motion | None = None
        self._stopping = threading.Event()
        self._last_write = 0.0
        self._threads: list[threading.Thread] = []

    # -- connection -------------------------------------------------------------------------
    def connect(self) -> Kdc101:
        spec = self._port_spec
        if isinstance(spec, str):
            url = spec if "://" in spec or spec.startswith("/") else find_port(spec)
            self.port = open_serial(
                url,
                baudrate=115200,
                bytesize=8,
                parity="N",
                stopbits=1,
                rtscts=True,
                timeout=0.05,
                exclusive=True if "://" not in url else None,
            )
        else:
            self.port = spec
        time.sleep(0.05)
        self.port.reset_input_buffer()
        self.port.reset_output_buffer()
        time.sleep(0.05)
        with contextlib.suppress(OSError, AttributeError, ValueError):  # a pty or a socket has no RTS line
            self.port.rts = True
        self._start_thread(self._read_loop, "reader")
        self.send(codec.short(MsgId.HW_NO_FLASH_PROGRAMMING))
        self.send(codec.short(MsgId.HW_STOP_UPDATEMSGS))
        self.info = codec.HardwareInfo.unpack(
            self.request(codec.short(MsgId.HW_REQ_INFO), MsgId.HW_GET_INFO).data
        )
        if self.info.model != "KDC101":
            self.close()
            raise RigError(f"{self.name}: the device is a {self.info.model!r}, not a KDC101")
        if self.expected_serial is not None and self.info.serial != self.expected_serial:
            self.close()
            raise RigError(
                f"{self.name}: expected the KDC101 with serial {self.expected_serial}, "
                f"found {self.info.serial} (are the X and Y cables swapped?)"
            )
        self.status()
        self._start_thread(self._keepalive_loop, "keepalive")
        return self

    def _start_thread(self, target: Any, role: str) -> None:
        thread = threading.Thread(target=target, name=f"kdc101-{self.name}-{role}", daemon=True)
        thread.start()
        self._threads.append(thread)

    def close(self) -> None:
        self._stopping.set()
        for thread in self._threads:
            if thread is not threading.current_thread():
                thread.join(timeout=2)
        if self.port is not None:
            with contextlib.suppress(OSError, serial.SerialException):
                self.port.close()

    def reconnect(self) -> Kdc101:
        """Open the line again after it was lost (the cable back in, the bridge restarted): a
        fresh connection, the cube identified anew. A motion cut off by the loss stays ended."""
        self.close()
        self._threads = []
        self._stopping = threading.Event()
        self._waiting, self._motion, self._stops_unanswered = None, None, []
        self.disconnected = None
        return self.connect()

    def __enter__(self) -> Kdc101:
        return self.connect()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # -- wire -------------------------------------------------------------------------------
    def send(self, frame: Frame) -> None:
        self._check_connected()
        with self._write_lock:
            gap = PACE_S - (time.monotonic() - self._last_write)
            if gap > 0:
                time.sleep(gap)
            try:
                self.port.write(frame.encode())
            except (OSError, serial.SerialException) as error:
                self._lost(error)
                raise Disconnected(f"{self.name}: the serial port failed: {error}") from None
            self._last_write = time.monotonic()

    def request(self, frame: Frame, reply_id: int, timeout: float | None = None) -> Frame:
        """Send ``frame`` and wait for the frame ``reply_id`` (or a device error)."""
        timeout = self.timeout_s if timeout is None else timeout
        with self._request_lock:
            event, box = threading.Event(), []
            self._waiting = (reply_id, event, box)
            try:
                self.send(frame)
                if not event.wait(timeout):
                    self._check_connected()
                    raise RigTimeout(
                        f"{self.name}: no {codec.NAMES.get(reply_id)} within {timeout:g} s after {frame.name}"
                    )
            finally:
                self._waiting = None
        result = box[0]
        if isinstance(result, BaseException):
            raise result
        return result

    def _check_connected(self) -> None:
        if self.disconnected is not None:
            raise Disconnected(f"{self.name}: disconnected ({self.disconnected})")

    def _lost(self, error: BaseException) -> None:
        if self.disconnected is None:
            self.disconnected = error
        failure = Disconnected(f"{self.name}: disconnected ({error})")
        waiting = self._waiting
        if waiting is not None:
            waiting[2].append(failure)
            waiting[1].set()
        motion = self._motion
        if motion is not None and not motion.done:
            motion._finish(error=failure)

    def _read_loop(self) -> None:
        reader = FrameReader(sender=codec.DEVICE)
        while not self._stopping.is_set():
            try:
                chunk = self.port.read(1)  # returns at the first byte (a larger read waits out the timeout)
                if chunk and self.port.in_waiting:
                    chunk += self.port.read(self.port.in_waiting)
            except (OSError, serial.SerialException, TypeError, AttributeError) as error:
                if not self._stopping.is_set():
                    self._lost(error)
                return
            if not chunk:
                continue
            skipped = reader.skipped
            frames = reader.feed(chunk)
            if reader.skipped > skipped:
                self.skipped_bytes = reader.skipped
                log.warning(
                    "%s: out of step (a noisy line?): passed over %d bytes",
                    self.name,
                    reader.skipped - skipped,
                )
            for frame in frames:
                try:
                    self._route(frame)
                except Exception as error:  # a frame we cannot read is skipped, never the reader's end
                    self.bad_frames += 1
                    log.warning("%s: skipped a malformed frame %s: %r", self.name, frame, error)

    def _route(self, frame: Frame) -> None:
        waiting, motion = self._waiting, self._motion
        if frame.msg_id in (MsgId.HW_RICHRESPONSE, MsgId.HW_RESPONSE):
            if frame.data:
                rich = codec.RichResponse.unpack(frame.data)
                error = DeviceError(self.name, rich.code, rich.text, rich.msg_ident)
            else:
                error = DeviceError(self.name, frame.param1, "fault needing operator attention")
            if waiting is not None:
                waiting[2].append(error)
                waiting[1].set()
            elif motion is not None and not motion.done:
                motion._finish(error=error)
            return
        status = None  # the position a status-bearing frame reports, if it can be right
        if frame.msg_id in (MsgId.MOT_GET_DCSTATUSUPDATE, MsgId.MOT_MOVE_COMPLETED, MsgId.MOT_MOVE_STOPPED):
            status = DcStatus.unpack(frame.data)
            if self._plausible(status):
                self.last_status = status
            else:  # a noisy line: its end-of-move still counts, its position is read again
                self.bad_frames += 1
                log.warning(
                    "%s: %s reports %s counts, beyond the travel: ignored", self.name, frame.name, status
                )
                status = None
        answered = None  # the serial a MOVE_STOPPED answers; None: unsolicited (a limit switch)
        if frame.msg_id == MsgId.MOT_MOVE_STOPPED:
            with self._stop_lock:
                stop_waiters, self._stop_waiters = self._stop_waiters, []
                if self._stops_unanswered:
                    answered = self._stops_unanswered.pop(0)
            for event in stop_waiters:
                event.set()
        if motion is not None and not motion.done:
            if frame.msg_id == MsgId.MOT_MOVE_COMPLETED and motion.kind in ("move", "jog"):
                motion._finish(final=status)
            elif frame.msg_id == MsgId.MOT_MOVE_HOMED and motion.kind == "home":
                motion._finish()
            elif frame.msg_id == MsgId.MOT_MOVE_STOPPED and (answered is None or motion.serial <= answered):
                motion._finish(final=status, stopped=True)
        if waiting is not None and frame.msg_id == waiting[0]:
            waiting[2].append(frame)
            waiting[1].set()

    def _plausible(self, status: DcStatus) -> bool:
        """Whether ``status``'s position can be the cube's: inside its travel, give or take
        :data:`HOMED_SLACK_MM` (a whole travel while not homed). APT frames carry no checksum, so
        a bit flipped on the line reads as a frame that parses; a position beyond the travel is
        the one sign of it the host can see (docs/apt.md, "Line noise")."""
        low, high = self.travel_mm
        slack = HOMED_SLACK_MM if status.has(StatusBits.HOMED) else high - low
        return low - slack <= self.scale.mm(status.position) <= high + slack

    def _keepalive_loop(self) -> None:
        while not self._stopping.wait(self.keepalive_s):
            if self.disconnected is not None:
                return
            try:
                self.send(codec.short(MsgId.MOT_ACK_DCSTATUSUPDATE, 0, 0))
            except RigError:
                return

    # -- commands ---------------------------------------------------------------------------
    def identify(self) -> None:
        """Flash the cube's front-panel LED (which cube is this axis?)."""
        self.send(codec.short(MsgId.MOD_IDENTIFY, 0, 0))

    def enable(self, on: bool = True) -> None:
        self.send(codec.short(MsgId.MOD_SET_CHANENABLESTATE, codec.CHANNEL, 0x01 if on else 0x02))

    def is_enabled(self) -> bool:
        reply = self.request(
            codec.short(MsgId.MOD_REQ_CHANENABLESTATE, codec.CHANNEL), MsgId.MOD_GET_CHANENABLESTATE
        )
        return reply.param2 == 0x01

    def status(self) -> AxisStatus:
        reply = self.request(
            codec.short(MsgId.MOT_REQ_DCSTATUSUPDATE, codec.CHANNEL), MsgId.MOT_GET_DCSTATUSUPDATE
        )
        status = DcStatus.unpack(reply.data)
        if not self._plausible(status):
            self.bad_frames += 1
            raise RigError(
                f"{self.name}: the cube reported {self.scale.mm(status.position):.4f} mm, beyond its "
                f"travel {self.travel_mm[0]:g}-{self.travel_mm[1]:g} mm (a noisy line?); position unknown"
            )
        self.last_status = status
        return AxisStatus(
            position_mm=self.scale.mm(status.position),
            homed=status.has(StatusBits.HOMED),
            moving=bool(status.bits & StatusBits.MOVING),
            enabled=status.has(StatusBits.ENABLED),
            forward_limit=status.has(StatusBits.FWD_HW_LIMIT),
            reverse_limit=status.has(StatusBits.REV_HW_LIMIT),
            error=bool(status.bits & (StatusBits.ERROR | StatusBits.MOTION_ERROR)),
            bits=status.bits,
        )

    def velocity_params(self) -> tuple[float, float]:
        """(maximum velocity mm/s, acceleration mm/s^2)."""
        reply = self.request(codec.short(MsgId.MOT_REQ_VELPARAMS, codec.CHANNEL), MsgId.MOT_GET_VELPARAMS)
        params = codec.VelocityParams.unpack(reply.data)
        return self.scale.velocity_mm_s(params.max_velocity), self.scale.acceleration_mm_s2(
            params.acceleration
        )

    def set_velocity_params(self, max_velocity_mm_s: float, acceleration_mm_s2: float) -> None:
        if not 0 < max_velocity_mm_s <= Z812_MAX_VELOCITY:
            raise ConfigError(
                "max_velocity_mm_s", f"must be in (0, {Z812_MAX_VELOCITY}]; got {max_velocity_mm_s}"
            )
        if not 0 < acceleration_mm_s2 <= Z812_MAX_ACCELERATION:
            raise ConfigError(
                "acceleration_mm_s2", f"must be in (0, {Z812_MAX_ACCELERATION}]; got {acceleration_mm_s2}"
            )
        params = codec.VelocityParams(
            0, self.scale.acceleration_units(acceleration_mm_s2), self.scale.velocity_units(max_velocity_mm_s)
        )
        self.send(codec.long(MsgId.MOT_SET_VELPARAMS, params.pack()))

    def home_params(self) -> codec.HomeParams:
        reply = self.request(codec.short(MsgId.MOT_REQ_HOMEPARAMS, codec.CHANNEL), MsgId.MOT_GET_HOMEPARAMS)
        return codec.HomeParams.unpack(reply.data)

    def set_home_velocity(self, velocity_mm_s: float) -> None:
        """The home parameters are read, only the velocity changed, and written back (zeros
        elsewhere send some stages the wrong way)."""
        current = self.home_params()
        wanted = self.scale.velocity_units(velocity_mm_s)
        if current.velocity != wanted:
            updated = codec.HomeParams(current.direction, current.limit_switch, wanted, current.offset)
            self.send(codec.long(MsgId.MOT_SET_HOMEPARAMS, updated.pack()))

    def home(self, velocity_mm_s: float | None = 1.0) -> Motion:
        """Home the axis at ``velocity_mm_s`` (None: with the home parameters as they are)."""
        if velocity_mm_s is not None:
            self.set_home_velocity(velocity_mm_s)
        return self._begin("home", None, codec.short(MsgId.MOT_MOVE_HOME, codec.CHANNEL))

    def check_travel(self, target_mm: float) -> None:
        low, high = self.travel_mm
        if not (low <= target_mm <= high):
            raise ConfigError(f"{self.name}_mm", f"must be in [{low:g}, {high:g}] mm; got {target_mm:.4f}")

    def move_to(self, position_mm: float) -> Motion:
        self.check_travel(position_mm)
        data = codec.channel_and_int(self.scale.counts(position_mm))
        return self._begin("move", position_mm, codec.long(MsgId.MOT_MOVE_ABSOLUTE, data))

    def move_by(self, distance_mm: float) -> Motion:
        start = self.status().position_mm
        self.check_travel(start + distance_mm)
        data = codec.channel_and_int(self.scale.counts(distance_mm))
        return self._begin("move", start + distance_mm, codec.long(MsgId.MOT_MOVE_RELATIVE, data))

    def jog(self, forward: bool, step_mm: float = 0.1) -> Motion:
        """One jog step (single-step mode) of ``step_mm``."""
        start = self.status().position_mm
        self.check_travel(start + (step_mm if forward else -step_mm))
        params = codec.JogParams(2, self.scale.counts(step_mm), 0, 0, 0, 2)
        current = codec.JogParams.unpack(
            self.request(codec.short(MsgId.MOT_REQ_JOGPARAMS, codec.CHANNEL), MsgId.MOT_GET_JOGPARAMS).data
        )
        params = codec.JogParams(
            2, params.step, current.min_velocity, current.acceleration, current.max_velocity, 2
        )
        self.send(codec.long(MsgId.MOT_SET_JOGPARAMS, params.pack()))
        target = start + (step_mm if forward else -step_mm)
        return self._begin("jog", target, codec.short(MsgId.MOT_MOVE_JOG, codec.CHANNEL, 1 if forward else 2))

    def _begin(self, kind: str, target_mm: float | None, frame: Frame) -> Motion:
        motion = Motion(self, kind, target_mm)
        with self._stop_lock:
            self._motion_serial += 1
            motion.serial = self._motion_serial
        previous, self._motion = self._motion, motion
        if previous is not None and not previous.done:
            previous._finish(stopped=True)  # superseded
        self.send(frame)
        return motion

    def send_stop(self, immediate: bool = True) -> threading.Event:
        """Send MOVE_STOP now and return the event MOVE_STOPPED sets. It never queues behind a
        request in progress (a status read can hold the request lock for ``timeout_s``): the frame
        only takes the write lock, and the reply is routed to its own waiters."""
        stopped = threading.Event()
        with self._stop_lock:
            self._stop_waiters.append(stopped)
            self._stops_unanswered.append(self._motion_serial)
            serial = self._motion_serial
        try:
            self.send(codec.short(MsgId.MOT_MOVE_STOP, codec.CHANNEL, 1 if immediate else 2))
        except RigError:
            with self._stop_lock, contextlib.suppress(ValueError):
                self._stop_waiters.remove(stopped)
                self._stops_unanswered.remove(serial)
            raise
        return stopped

    def stop(self, immediate: bool = True, timeout: float | None = None) -> None:
        """Stop the axis (always tried, even mid-fault) and wait for MOVE_STOPPED briefly."""
        timeout = self.timeout_s if timeout is None else timeout
        if not self.send_stop(immediate).wait(timeout):
            self._check_connected()
            raise RigTimeout(f"{self.name}: no MOVE_STOPPED within {timeout:g} s after MOVE_STOP")
