"""The rig: APT codec against golden frames, the KDC101 driver against the project's emulator
(in process and over TCP), faults, steering, the laser interlock and the simulated rig."""

from __future__ import annotations

import itertools
import math
import time

import pytest

from lcn_core.errors import ConfigError
from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import FrameReader, MsgId
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.apt.emulator_transports import Kdc101TcpServer, register_emulator
from lcn_core.rig.apt.kdc101 import Kdc101
from lcn_core.rig.apt.motion import DeviceError
from lcn_core.rig.apt.motion_profile import profile_duration
from lcn_core.rig.apt.units import AxisScale
from lcn_core.rig.errors import Disconnected, RigError, RigRefused, RigTimeout
from lcn_core.rig.laser import Interlock, SimulatedLaser
from lcn_core.rig.shutter.emulator import LineTcpServer
from lcn_core.rig.shutter.emulator import register_emulator as register_gate
from lcn_core.rig.shutter.line_laser import SerialLaser
from lcn_core.rig.shutter.line_model import LineLaserModel
from lcn_core.rig.steering import FittedSteering, LinearSteering
from lcn_core.rig.twin import SimulatedRig
from tests.serving import free_port
from tests.waiting import HANG_S, eventually

GOLDEN = [
    (codec.short(MsgId.MOD_IDENTIFY), "23 02 00 00 50 01"),
    (codec.short(MsgId.MOD_SET_CHANENABLESTATE, 1, 1), "10 02 01 01 50 01"),
    (codec.short(MsgId.MOT_MOVE_HOME, 1), "43 04 01 00 50 01"),
    (
        codec.long(MsgId.MOT_MOVE_ABSOLUTE, codec.channel_and_int(34555)),
        "53 04 06 00 d0 01 01 00 fb 86 00 00",
    ),
    (codec.short(MsgId.MOT_MOVE_ABSOLUTE, 1), "53 04 01 00 50 01"),
    (
        codec.long(MsgId.MOT_MOVE_RELATIVE, codec.channel_and_int(-1000)),
        "48 04 06 00 d0 01 01 00 18 fc ff ff",
    ),
    (codec.short(MsgId.MOT_MOVE_STOP, 1, 2), "65 04 01 02 50 01"),
    (codec.short(MsgId.MOT_REQ_DCSTATUSUPDATE, 1), "90 04 01 00 50 01"),
    (codec.short(MsgId.MOT_ACK_DCSTATUSUPDATE), "92 04 00 00 50 01"),
    (codec.short(MsgId.HW_REQ_INFO), "05 00 00 00 50 01"),
    (codec.short(MsgId.HW_NO_FLASH_PROGRAMMING), "18 00 00 00 50 01"),
    (codec.short(MsgId.HW_START_UPDATEMSGS), "11 00 00 00 50 01"),
    (codec.short(MsgId.HW_STOP_UPDATEMSGS), "12 00 00 00 50 01"),
    (
        codec.long(MsgId.MOT_SET_VELPARAMS, codec.VelocityParams(0, 396, 1777857).pack()),
        "13 04 0e 00 d0 01 01 00 00 00 00 00 8c 01 00 00 c1 20 1b 00",
    ),
]
_names = itertools.count()


@pytest.mark.parametrize(("frame", "golden"), GOLDEN, ids=[f.name for f, _ in GOLDEN])
def test_codec_matches_the_golden_frames_both_ways(frame, golden):
    encoded = frame.encode()
    assert encoded.hex(" ") == golden
    assert FrameReader().feed(encoded) == [frame]


def test_reader_reassembles_split_frames_and_rejects_garbage():
    status = codec.long(
        MsgId.MOT_GET_DCSTATUSUPDATE, codec.DcStatus(-12345, 7, 0x80000400).pack(), to_device=False
    )
    stream = status.encode() + codec.short(MsgId.MOT_MOVE_HOMED, 1, to_device=False).encode()
    reader = FrameReader(sender=codec.DEVICE)
    frames = [f for i in range(0, len(stream), 5) for f in reader.feed(stream[i : i + 5])]
    assert [f.msg_id for f in frames] == [MsgId.MOT_GET_DCSTATUSUPDATE, MsgId.MOT_MOVE_HOMED]
    decoded = codec.DcStatus.unpack(frames[0].data)
    assert (decoded.position, decoded.velocity, decoded.bits) == (-12345, 7, 0x80000400)
    info = codec.HardwareInfo(27253885, notes="x axis")
    assert codec.HardwareInfo.unpack(info.pack()) == info and len(info.pack()) == 84
    rich = codec.RichResponse(0x0453, 0x2B, "motor channel is disabled")
    assert codec.RichResponse.unpack(rich.pack()) == rich
    garbage = bytes.fromhex("53 04 ff ff d0 01")  # a header announcing 65535 data bytes
    reader = FrameReader(sender=codec.DEVICE)
    assert reader.feed(garbage + stream) == frames and reader.skipped == len(garbage)


def test_reader_finds_its_step_again_after_any_flipped_bit():
    """Line noise (APT has no checksum): whichever bit of a frame is flipped, a wrong length or
    route included, the reader is back in step within two frames and reads the rest exactly;
    nothing it reads is thrown away whole (docs/apt.md, "Line noise")."""
    status = codec.DcStatus(-12345, 7, 0x80000400).pack()
    sent = [
        codec.long(MsgId.MOT_GET_DCSTATUSUPDATE, status, to_device=False),
        codec.long(MsgId.MOT_MOVE_COMPLETED, status, to_device=False),
        codec.short(MsgId.MOT_MOVE_HOMED, 1, to_device=False),
        codec.long(MsgId.MOT_GET_DCSTATUSUPDATE, status, to_device=False),
        codec.long(MsgId.MOT_MOVE_STOPPED, status, to_device=False),
        codec.short(MsgId.MOT_MOVE_HOMED, 1, to_device=False),
        codec.long(MsgId.MOT_GET_DCSTATUSUPDATE, status, to_device=False),
        codec.long(MsgId.MOT_MOVE_COMPLETED, status, to_device=False),
    ]
    noisy = 1  # the frame a bit is flipped in
    head = b"".join(f.encode() for f in sent[:noisy])
    tail = b"".join(f.encode() for f in sent[noisy + 1 :])
    for frame in (sent[noisy], sent[2]):
        encoded = frame.encode()
        for bit in range(8 * len(encoded)):
            flipped = bytearray(encoded)
            flipped[bit // 8] ^= 1 << (bit % 8)
            reader = FrameReader(sender=codec.DEVICE)
            stream = head + bytes(flipped) + tail
            read = [f for i in range(0, len(stream), 7) for f in reader.feed(stream[i : i + 7])]
            assert read[:noisy] == sent[:noisy]
            assert read[-(len(sent) - noisy - 3) :] == sent[noisy + 3 :], f"bit {bit} of {frame.name}"


def test_z812_units():
    scale = AxisScale()
    assert scale.counts(1.0) == 34555 and scale.velocity_units(2.3) == 1777857
    assert scale.acceleration_units(1.5) == 396 and abs(scale.velocity_units(1.0) - 772981) <= 1
    assert scale.mm(scale.counts(6.0)) == pytest.approx(6.0, abs=1e-4)
    assert AxisScale(34304).counts(6.0) == 205824  # the older figure, kept configurable


# -- the driver against the in-process emulator ---------------------------------------------------
@pytest.fixture
def cube():
    model = Kdc101Model(Kdc101Config(serial=27253885))
    url = register_emulator(f"test{next(_names)}", model)
    driver = Kdc101(url, name="x", expected_serial=27253885, timeout_s=1.0).connect()
    yield model, driver
    driver.close()


def test_connect_runs_the_start_up_sequence_and_checks_the_device(cube):
    model, driver = cube
    assert [f.msg_id for f in model.received[:3]] == [
        MsgId.HW_NO_FLASH_PROGRAMMING,
        MsgId.HW_STOP_UPDATEMSGS,
        MsgId.HW_REQ_INFO,
    ]
    assert driver.info.model == "KDC101" and driver.info.serial == 27253885 and driver.info.stage_id == 10
    assert not any(f.msg_id == MsgId.MOT_MOVE_HOME for f in model.received)  # never homes by itself
    other = register_emulator(f"test{next(_names)}", Kdc101Model(Kdc101Config(serial=27000099)))
    with pytest.raises(RigError, match="expected the KDC101 with serial 27253885, found 27000099"):
        Kdc101(other, name="y", expected_serial=27253885).connect()


@pytest.mark.slow
def test_every_command(cube):
    model, driver = cube
    driver.identify()
    assert driver.is_enabled()  # a cube powers up with its channel enabled
    driver.enable(False)
    assert not driver.is_enabled()
    driver.enable()
    assert driver.is_enabled() and driver.status().enabled
    driver.set_velocity_params(2.0, 3.0)
    velocity, acceleration = driver.velocity_params()
    assert velocity == pytest.approx(2.0, abs=1e-5) and acceleration == pytest.approx(3.0, abs=0.01)

    model.home = codec.HomeParams(
        direction=2, limit_switch=1, velocity=0, offset=123
    )  # a cube out of the box
    assert driver.home(velocity_mm_s=2.0).wait(10) == pytest.approx(0.0)
    written = codec.HomeParams.unpack(
        next(f for f in model.received if f.msg_id == MsgId.MOT_SET_HOMEPARAMS).data
    )
    assert (written.direction, written.limit_switch, written.offset) == (2, 1, 123)  # read, modify, write
    assert written.velocity == AxisScale().velocity_units(2.0)
    assert driver.status().homed

    assert driver.move_to(1.5).wait(10) == pytest.approx(1.5, abs=1e-4)
    assert driver.move_by(-0.5).wait(10) == pytest.approx(1.0, abs=1e-4)
    assert driver.jog(forward=True, step_mm=0.25).wait(10) == pytest.approx(1.25, abs=1e-4)
    status = driver.status()
    assert not status.moving and status.position_mm == pytest.approx(1.25, abs=1e-4)

    motion = driver.move_to(11.0)
    eventually(lambda: driver.status().position_mm > 1.3, what="the move getting under way")
    driver.stop(immediate=True)
    with pytest.raises(RigError, match="ended early"):
        motion.wait(5)
    stopped_at = driver.status().position_mm
    assert 1.25 < stopped_at < 11.0 and not driver.status().moving
    assert model.identified == 1
    eventually(  # the keepalive
        lambda: any(f.msg_id == MsgId.MOT_ACK_DCSTATUSUPDATE for f in model.received), what="a keepalive"
    )


@pytest.mark.slow
def test_the_reply_to_an_earlier_stop_does_not_end_the_next_move(cube):
    """A rig's stop sends MOVE_STOP twice (the second for a move that slipped past the cancel);
    both are answered, and the second MOVE_STOPPED must not be taken for the end of the move
    that follows (it made the next fire fail: "move ended early")."""
    _, driver = cube
    driver.enable()
    for i in range(10):
        driver.move_to(3.0 + i % 2)
        first, second = driver.send_stop(), driver.send_stop()
        assert first.wait(1.0) and second.wait(1.0)  # each stop has its answer
        target = driver.status().position_mm + 0.02  # a short move: it must run to its end
        assert driver.move_to(target).wait(10) == pytest.approx(target, abs=1e-3)


def test_out_of_range_moves_are_refused_before_anything_is_sent(cube):
    model, driver = cube
    driver.enable()
    sent = len(model.received)
    for bad in (-0.1, 12.5, math.inf):
        with pytest.raises(ConfigError, match=r"x_mm: must be in \[0, 12\] mm"):
            driver.move_to(bad)
    assert len(model.received) == sent


def test_an_error_reply_surfaces_its_code_and_text(cube):
    model, driver = cube
    model.error_on(MsgId.MOT_REQ_VELPARAMS, 0x25, "EEPROM checksum")
    with pytest.raises(DeviceError, match="device error 37: EEPROM checksum") as raised:
        driver.velocity_params()
    assert raised.value.code == 0x25 and raised.value.msg_ident == MsgId.MOT_REQ_VELPARAMS
    driver.enable(False)  # a cube powers up enabled (docs/apt.md)
    with pytest.raises(DeviceError, match="motor channel is disabled"):  # moving a disabled channel
        driver.move_to(2.0).wait(5)


@pytest.mark.slow
def test_silence_times_out_and_a_stalled_move_is_stopped(cube):
    model, driver = cube
    driver.enable()
    model.stall = True
    with pytest.raises(RigTimeout, match=r"move to 2\.0000 mm did not complete within 0\.5 s; axis stopped"):
        driver.move_to(2.0).wait(0.5)
    assert model.received[-1].msg_id == MsgId.MOT_MOVE_STOP
    model.silent = True
    with pytest.raises(RigTimeout, match="no MOT_GET_DCSTATUSUPDATE within 1 s"):
        driver.status()


NOISY_WAIT_S = 1.0  # a move of 0.2 mm takes a tenth of that; a lost end-of-move fails by it


@pytest.mark.slow
@pytest.mark.parametrize("noise_seed", [4, 6])  # noise that left the reader out of step for good
def test_on_a_noisy_line_a_move_ends_where_the_cube_is_or_fails_saying_so(noise_seed):
    """Line noise (the emulator's corrupt fault: a bit flipped in every third frame the cube
    sends; APT has no checksum): the driver never reports a position the cube is not at. A
    position beyond the travel is read again or refused; a lost reply fails the move by its
    timeout; and once the noise stops, the reader is back in step: moves and status reads are
    right again (these seeds once left an axis deaf until a restart)."""
    model = Kdc101Model(Kdc101Config(serial=27253885, noise_seed=noise_seed))
    url = register_emulator(f"test{next(_names)}", model)
    driver = Kdc101(url, name="x", expected_serial=27253885, timeout_s=1.0).connect()
    driver.enable()
    model.corrupt = True

    def where_the_cube_is() -> float:
        return model.config.scale.mm(model.dc_status(model.clock()).position)

    done = 0
    for i in range(10):
        try:
            reached = driver.move_to(1.0 + 0.2 * i).wait(NOISY_WAIT_S)  # a lost end-of-move: this timeout
        except RigError:
            continue
        done += 1
        assert reached == pytest.approx(where_the_cube_is(), abs=1e-3)
    assert model.corrupted >= 3 and done >= 1
    model.corrupt = False
    assert driver.move_to(2.0).wait(HANG_S) == pytest.approx(2.0, abs=1e-3)
    assert driver.status().position_mm == pytest.approx(where_the_cube_is(), abs=1e-3)
    driver.close()


def test_a_disconnect_mid_move_fails_the_move(cube):
    model, driver = cube
    driver.enable()
    motion = driver.move_to(10.0)
    time.sleep(0.2)
    model.disconnect()
    with pytest.raises(Disconnected, match="x: disconnected"):
        motion.wait(5)
    with pytest.raises(Disconnected):
        driver.status()


@pytest.mark.slow
def test_the_driver_over_tcp_and_the_emulator_command(tmp_path):
    import subprocess
    import sys

    port = free_port()
    process = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "emulator", "kdc101", "--serial", "27253885", "--port", str(port)],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert f"socket://127.0.0.1:{port}" in process.stdout.readline()
        with Kdc101(f"socket://127.0.0.1:{port}", name="y", expected_serial=27253885) as driver:
            driver.enable()
            assert driver.move_to(0.5).wait(10) == pytest.approx(0.5, abs=1e-4)
            assert driver.status().position_mm == pytest.approx(0.5, abs=1e-4)
    finally:
        process.terminate()
        process.wait(10)
    server = Kdc101TcpServer(Kdc101Model(Kdc101Config(serial=27000007))).start()
    try:
        driver = Kdc101(server.url, name="x").connect()
        server.model.disconnect()
        with pytest.raises(Disconnected):
            deadline = time.monotonic() + HANG_S
            while time.monotonic() < deadline:
                driver.status()
                time.sleep(0.02)
        driver.close()
    finally:
        server.close()


# -- steering ----------------------------------------------------------------------------------------
def test_thesis_steering_and_its_reachable_range():
    steering = LinearSteering()
    x, y = steering.to_motor(0.0, 0.0)
    assert (x, y) == pytest.approx((7.40389 + 0.0534 + 0.0029, 9.42645 - 0.0670))
    assert steering.to_motor(93.05264, 74.442112) == pytest.approx((5.34398 + 0.0563, 6.99811 - 0.0670))
    for point in [(10.0, 20.0), (50.5, 60.25)]:
        assert steering.to_workspace(*steering.to_motor(*point)) == pytest.approx(point)
    with pytest.raises(ConfigError, match=r"x_mm: must be in \[0, 93.0526\] mm \(the reachable workspace\)"):
        steering.to_motor(120.0, 10.0)


def test_fitted_steering_reports_its_residuals():
    truth = LinearSteering()
    spots = [(x, y) for x in (10.0, 40.0, 70.0) for y in (10.0, 35.0, 60.0)]
    motors = [truth.to_motor(*s) for s in spots]
    affine = FittedSteering.fit(motors, spots)
    assert affine.rms_residual_mm < 1e-9  # the thesis map is affine
    assert affine.to_motor(25.0, 25.0) == pytest.approx(truth.to_motor(25.0, 25.0))
    noisy = [(m[0] + 0.001 * (i % 3 - 1), m[1]) for i, m in enumerate(motors)]
    rough = FittedSteering.fit(noisy, spots, model="homography")
    assert 0 < rough.rms_residual_mm <= rough.max_residual_mm < 0.2
    with pytest.raises(ConfigError, match="needs at least 4 pairs"):
        FittedSteering.fit(motors[:3], spots[:3], model="homography")


# -- laser and interlock -------------------------------------------------------------------------------
def test_interlock_watchdog_and_latching_estop():
    laser = SimulatedLaser()
    interlock = Interlock(laser, max_on_s=0.5)
    with pytest.raises(RigRefused, match="disarmed"):
        interlock.begin_fire(0.1)
    assert not laser.on
    interlock.arm()
    with pytest.raises(ConfigError, match=r"duration_s: must be in \(0, 0.5\] s"):
        interlock.begin_fire(2.0)
    interlock.begin_fire(0.1)  # and nobody ends it: the watchdog must
    assert laser.on and interlock.state == "firing"
    eventually(lambda: not laser.on, what="the watchdog turning the laser off")
    assert interlock.watchdog_trips == 1 and interlock.state == "armed"
    on, off = laser.pulses[-1]
    assert off - on >= 0.1  # not before its time

    interlock.estop("test")
    assert interlock.state == "estopped" and not laser.armed
    with pytest.raises(RigRefused, match="reset it before arming"):
        interlock.arm()
    interlock.reset()
    interlock.arm()
    assert interlock.state == "armed"


def test_serial_laser_speaks_the_line_protocol():
    device = LineLaserModel()
    laser = SerialLaser(register_gate(f"line{next(_names)}", device))
    with pytest.raises(RigRefused, match="'ON' refused: not armed"):
        laser.output(True)
    laser.arm()
    laser.set_power(1.0)
    laser.output(True)
    assert laser.state() == (True, True, 1.0)
    laser.output(False)
    with pytest.raises(ConfigError, match=r"power_w: must be in \[0, 2.5\] W"):
        laser.set_power(3.0)
    assert device.received == ["ON", "ARM", "POWER 1.000", "ON", "STATE?", "OFF"]
    laser.close()


# -- the simulated rig ---------------------------------------------------------------------------------
@pytest.fixture
def twin():
    rig = SimulatedRig(stage=1)
    yield rig
    rig.close()


@pytest.mark.slow
def test_firing_each_leg_moves_the_robot_as_the_leg_implies(twin):
    with pytest.raises(RigRefused, match="disarmed"):
        twin.fire(2, 0.05)
    twin.arm().wait()
    start = twin.observe()
    forward = twin.fire(2, 0.05).wait()
    assert forward.hit == "middle" and forward.settle_ms > 0
    moved = math.dist(forward.pose_after.middle, start.middle)
    assert moved == pytest.approx(20.0 * twin.workspace.mm_per_unit)  # one step forward, no turn
    assert forward.pose_after.angle_deg == start.angle_deg
    left = twin.fire(1, 0.05).wait()
    assert left.hit == "left" and left.pose_after.angle_deg == pytest.approx(start.angle_deg - 25.0)
    right = twin.fire(3, 0.05).wait()
    assert right.hit == "right" and right.pose_after.angle_deg == pytest.approx(start.angle_deg)
    assert math.dist(right.spot_mm, left.pose_after.right) < 0.01  # the mirror really went there
    assert len(twin.interlock.laser.pulses) == 3 and not twin.interlock.laser.on


@pytest.mark.slow
def test_a_miscalibrated_mirror_misses_and_nothing_moves():
    true = LinearSteering(x={**LinearSteering().x, "offset": LinearSteering().x["offset"] + 0.05})
    rig = SimulatedRig(stage=1, true_steering=true)
    try:
        rig.arm().wait()
        before = rig.observe()
        result = rig.fire(2, 0.05).wait()
        assert result.hit is None and rig.observe().middle == before.middle
    finally:
        rig.close()


def test_a_disconnect_puts_the_rig_in_fault_with_the_laser_off(twin):
    twin.arm().wait()
    status = twin.goto(80.0, 70.0)  # a long move ...
    time.sleep(0.2)
    twin.models[0].disconnect()  # ... and the x cable comes out
    with pytest.raises(Disconnected):
        status.wait(10)
    state = twin.state()
    assert state.interlock == "fault" and "disconnected" in state.last_error
    assert not twin.interlock.laser.on
    with pytest.raises(RigRefused, match="fault"):
        twin.fire(2, 0.05)


@pytest.mark.slow
def test_estop_latches_until_reset(twin):
    twin.arm().wait()
    twin.estop().wait()
    for action in (lambda: twin.fire(1, 0.05), lambda: twin.goto(30, 30)):
        with pytest.raises(RigRefused, match="estopped"):
            action()
    with pytest.raises(RigRefused):
        twin.arm().wait()
    twin.reset().wait()
    twin.arm().wait()
    assert twin.fire(2, 0.05).wait().hit == "middle"


# -- the emulator's own model, on an injected clock ----------------------------------------------------
class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_emulated_motion_follows_the_trapezoid_on_an_injected_clock():
    clock = FakeClock()
    model = Kdc101Model(Kdc101Config(start_mm=0.0), clock=clock)
    model.handle(codec.short(MsgId.MOD_SET_CHANENABLESTATE, 1, 1))
    model.handle(codec.long(MsgId.MOT_MOVE_ABSOLUTE, codec.channel_and_int(AxisScale().counts(6.0))))
    duration, peak = profile_duration(6.0, 2.3, 1.5)  # mm, mm/s, mm/s^2: ramps of 1.76 mm each way
    assert duration == pytest.approx(2 * 2.3 / 1.5 + (6.0 - 2.3**2 / 1.5) / 2.3) and peak == 2.3
    short_move = profile_duration(2.0, 2.3, 1.5)  # too short to reach 2.3 mm/s: a triangle
    assert short_move == pytest.approx((2 * math.sqrt(2.0 * 1.5) / 1.5, math.sqrt(2.0 * 1.5)))
    assert model.motion.duration == pytest.approx(duration, rel=1e-3)  # APT units round the 1.5 mm/s^2
    clock.now += model.motion.duration / 2
    assert model.advance() == [] and model.position_mm() == pytest.approx(3.0, abs=1e-5)  # symmetric
    status = codec.DcStatus.unpack(model.handle(codec.short(MsgId.MOT_REQ_DCSTATUSUPDATE, 1))[0].data)
    assert status.has(codec.StatusBits.MOVING_FWD) and not status.has(codec.StatusBits.SETTLED)
    clock.now = model.motion.start_time + model.motion.duration + 1e-6
    [done] = model.advance()
    assert done.msg_id == MsgId.MOT_MOVE_COMPLETED and codec.DcStatus.unpack(done.data).has(
        codec.StatusBits.SETTLED
    )


def test_status_updates_stop_after_fifty_without_a_keepalive():
    clock = FakeClock()
    model = Kdc101Model(clock=clock)
    model.handle(codec.short(MsgId.HW_START_UPDATEMSGS))
    sent = 0
    for _ in range(80):
        clock.now += 0.1
        sent += len(model.advance())
    assert sent == 50
    model.handle(codec.short(MsgId.MOT_ACK_DCSTATUSUPDATE))
    clock.now += 0.1
    assert len(model.advance()) == 1


@pytest.mark.slow
def test_a_limit_switch_ends_a_move_early(tmp_path):
    model = Kdc101Model(Kdc101Config(travel_mm=5.0, start_mm=4.0))  # shorter than the driver's soft limit
    driver = Kdc101(register_emulator(f"test{next(_names)}", model), name="x").connect()
    try:
        driver.enable()
        with pytest.raises(RigError, match="ended early"):
            driver.move_to(6.0).wait(10)
        status = driver.status()
        assert status.forward_limit and not status.reverse_limit
        assert status.position_mm == pytest.approx(5.0, abs=1e-4)
    finally:
        driver.close()


def test_ports_are_found_by_serial_number(monkeypatch):
    from serial.tools import list_ports, list_ports_common

    from lcn_core.rig.apt import usb_ports

    def port(device: str, serial_number: str, pid: int = 0xFAF0):
        info = list_ports_common.ListPortInfo(device, skip_link_detection=True)
        info.vid, info.pid, info.serial_number = 0x0403, pid, serial_number
        return info

    found = [
        port("/dev/ttyUSB0", "27000001"),
        port("/dev/ttyUSB1", "27253885"),
        port("/dev/ttyUSB2", "27253885", 0x6001),
    ]
    monkeypatch.setattr(list_ports, "comports", lambda: found)
    assert usb_ports.find_port("27253885") == "/dev/ttyUSB1"
    with pytest.raises(RigError, match=r"no KDC101 with serial number 27999999 .*27000001 at /dev/ttyUSB0"):
        usb_ports.find_port("27999999")


def test_a_fire_while_disarmed_moves_nothing(twin):
    sent = [len(m.received) for m in twin.models]
    with pytest.raises(RigRefused):
        twin.fire(1, 0.05)
    assert [len(m.received) for m in twin.models] == sent and not twin.interlock.laser.pulses


@pytest.mark.slow
def test_the_hardware_rig_composes_real_drivers_laser_and_pose_source():
    from lcn_core.rig.hardware import HardwareRig
    from lcn_core.workspace import RobotPose

    servers = [
        Kdc101TcpServer(Kdc101Model(Kdc101Config(serial=s, start_mm=6.0))).start()
        for s in (27000001, 27000002)
    ]
    device = LineTcpServer(LineLaserModel()).start()  # the laser controller on a real TCP socket
    pose = RobotPose((30.0, 30.0), (31.0, 30.0), (32.0, 30.0), 0.0, None, time.time(), 0.9)
    rig = HardwareRig(servers[0].url, servers[1].url, SerialLaser(device.url), pose_source=lambda: pose)
    try:
        with pytest.raises(RigRefused):
            rig.fire(2, 0.05)
        rig.arm().wait()
        result = rig.fire(3, 0.05).wait()
        assert math.dist(result.spot_mm, (32.0, 30.0)) < 0.01
        assert device.model.received[:3] == ["ARM", "ON 50", "OFF"] and not device.model.on
    finally:
        rig.close()
        device.close()
        for server in servers:
            server.close()


def test_a_fast_twin_still_hears_the_end_of_every_move():
    """A cube stops its unsolicited messages, an end of move among them, after 50 without a
    keepalive. A twin 50 times faster than real time makes 50 moves well within a real second, so
    with a keepalive once a real second its 51st move never ended (a closed loop timed out under
    load); the keepalive runs on the emulators' clock now."""
    from lcn_core.rig.twin import SimulatedRig

    rig = SimulatedRig(stage=1, time_scale=50.0)
    try:
        for i in range(80):
            rig.goto(40.0 + (i % 2) * 0.2, 30.0).wait(3.0)
    finally:
        rig.close()
