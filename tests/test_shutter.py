"""The device-timed beam gates: the Thorlabs SC10 driver and the line protocol's ``ON <ms>``,
against the project's emulators (in process and over a real TCP socket), their timers, the
interlock input, and replies that fall out of step."""

from __future__ import annotations

import itertools
import time

import pytest

from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigError, RigRefused
from lcn_core.rig.laser import Interlock
from lcn_core.rig.shutter.emulator import LineTcpServer, register_emulator
from lcn_core.rig.shutter.line_laser import SerialLaser
from lcn_core.rig.shutter.line_model import LineLaserModel
from lcn_core.rig.shutter.sc10 import Sc10Shutter
from lcn_core.rig.shutter.sc10_model import Sc10Model
from tests.test_rig import FakeClock  # the emulators' injected clock
from tests.waiting import eventually

_names = itertools.count()


def test_the_sc10_model_echoes_prompts_and_times_a_single_shot_on_its_own_clock():
    clock = FakeClock()
    start = clock.now
    model = Sc10Model(clock=clock)
    assert model.handle("id?").startswith("id?\rTHORLABS SC10") and model.handle("id?").endswith("\r> ")
    assert model.handle("mode=3") == "mode=3\r> "
    assert model.handle("mode?") == "mode?\r3\r> "
    assert model.handle("open=250") == "open=250\r> "
    assert model.handle("open=1000000") == "open=1000000\rCMD_ARG_INVALID\r> "
    assert model.handle("fire!") == "fire!\rCMD_NOT_DEFINED\r> "
    model.handle("ens")
    assert model.handle("closed?") == "closed?\r0\r> "
    clock.now += 0.2499
    model.advance()
    assert model.handle("closed?") == "closed?\r0\r> "
    clock.now += 0.01
    model.advance()  # no host command needed: the controller's timer shut it
    assert model.openings == [(start, pytest.approx(start + 0.25))] and model.handle("ens?") == "ens?\r0\r> "
    model.trip_interlock()
    model.handle("ens")
    assert len(model.openings) == 1  # a tripped interlock keeps the shutter shut


def test_the_sc10_driver_fires_timed_single_shots_and_closes_early_on_demand():
    model = Sc10Model()
    shutter = Sc10Shutter(register_emulator(f"sc10-{next(_names)}", model))
    assert shutter.identify().startswith("THORLABS SC10")
    with pytest.raises(RigRefused, match="not armed"):
        shutter.output_for(0.1)
    shutter.arm()
    assert model.values["mode"] == 3 and model.values["trig"] == 0
    shutter.output_for(0.1)
    assert model.values["open"] == 100 and model.beam.closes_at is not None
    time.sleep(0.15)
    model.advance()
    opened, closed = model.openings[-1]
    assert closed is not None and closed - opened == pytest.approx(0.1, abs=1e-9)
    shutter.output_for(5.0)
    time.sleep(0.05)
    shutter.output(False)  # a stop: closed long before its 5 s
    opened, closed = model.openings[-1]
    assert closed is not None and closed - opened < 5.0 and model.values["mode"] == 3
    with pytest.raises(ConfigError, match="power_w"):
        shutter.set_power(1.0)
    shutter.disarm()
    assert model.values["mode"] == 1
    model.trip_interlock()
    with pytest.raises(RigRefused, match="interlock input is tripped"):
        shutter.arm()
    shutter.close()


def test_an_sc10_reply_out_of_step_is_a_fault_that_shuts_the_shutter():
    model = Sc10Model()
    shutter = Sc10Shutter(register_emulator(f"sc10-{next(_names)}", model), timeout_s=0.2)
    interlock = Interlock(shutter, max_on_s=10)
    interlock.arm()
    interlock.begin_fire(5.0)
    assert model.beam.open
    original, stale = model.handle, [original_reply := model.handle("id?")]
    model.handle = lambda command: stale.pop() if stale else original(command)  # one reply out of step
    with pytest.raises(RigError, match="out of step; shutter closed"):
        interlock.end_fire()
    assert original_reply.startswith("id?")
    assert not model.beam.open and interlock.state == "fault"


def test_the_line_protocol_times_a_fire_on_the_device():
    model = LineLaserModel()
    laser = SerialLaser(register_emulator(f"line-{next(_names)}", model))
    laser.arm()
    laser.output_for(0.08)
    assert model.received[-1] == "ON 80" and model.on
    time.sleep(0.12)
    model.advance()
    opened, closed = model.openings[-1]
    assert not model.on and closed - opened == pytest.approx(0.08, abs=1e-9)
    with pytest.raises(ConfigError, match="duration_s: must be at most 60 s"):
        laser.output_for(61)
    laser.close()


def test_a_late_reply_is_never_taken_as_the_next_commands_answer():
    model = LineLaserModel()
    laser = SerialLaser(register_emulator(f"line-{next(_names)}", model), timeout_s=0.1)
    laser.arm()
    model.reply_delay_s = 0.3  # the controller answers after the driver gave up
    with pytest.raises(
        RigError, match=r"no reply within 0\.1 s to 'ON 5000': out of step; output turned off"
    ):
        laser.output_for(5.0)
    model.reply_delay_s = 0.0
    time.sleep(0.35)  # the late "OK ON 5000" (and the OFF's answer) are now waiting on the line
    assert model.received[-1] == "OFF" and not model.on  # the driver turned it off at once
    laser.output(False)  # flushed first: its own answer is what it reads
    assert laser.state() == (True, False, 1.0)
    laser.close()


@pytest.mark.slow
def test_the_gates_over_a_real_tcp_socket_and_the_emulator_command(tmp_path):
    import subprocess
    import sys

    from tests.serving import REPO, free_port

    server = LineTcpServer(Sc10Model()).start()
    try:
        shutter = Sc10Shutter(server.url)
        shutter.arm()
        shutter.output_for(0.05)
        # nobody talks to it: the emulator's own timer shuts it
        eventually(lambda: server.model.openings[-1][1] is not None, what="the emulator's timer")
        opened, closed = server.model.openings[-1]
        assert closed is not None and closed - opened == pytest.approx(0.05, abs=1e-9)
        shutter.close()
    finally:
        server.close()
    port = free_port()
    for device, check in (("sc10", lambda url: Sc10Shutter(url).identify()), ("line", None)):
        process = subprocess.Popen(
            [sys.executable, "-m", "app.cli", "emulator", device, "--port", str(port)],
            cwd=REPO,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert f"socket://127.0.0.1:{port}" in process.stdout.readline()
            if check is not None:
                assert check(f"socket://127.0.0.1:{port}").startswith("THORLABS SC10")
            else:
                laser = SerialLaser(f"socket://127.0.0.1:{port}")
                laser.arm()
                assert laser.state()[0]
                laser.close()
        finally:
            process.terminate()
            process.wait(10)


def test_the_sc10_model_repeats_and_cycles_on_its_own_timer():
    clock = FakeClock()
    start = clock.now
    model = Sc10Model(clock=clock)
    for command in ("mode=4", "open=100", "shut=50", "rep=2", "ens"):
        model.handle(command)
    for _ in range(40):  # 0.4 s in 10 ms ticks
        clock.now += 0.01
        model.advance()
    assert model.openings == [
        (start, pytest.approx(start + 0.1)),
        (pytest.approx(start + 0.15), pytest.approx(start + 0.25)),
    ]
    assert not model.enabled  # two repeats, then done
    model.handle("mode=2")  # auto: open and shut until the enable is toggled off
    model.handle("ens")
    for _ in range(40):
        clock.now += 0.01
        model.advance()
    assert len(model.openings) == 2 + 3 and model.enabled
    model.handle("ens")
    assert not model.enabled and not model.beam.open
