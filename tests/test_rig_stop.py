"""Stop, e-stop and disarm cancel the queue at once; nothing moves or fires after their reply; the
e-stop latch keeps its reason; a motor stop never queues behind another request on the line."""

from __future__ import annotations

import threading
import time

import pytest

from lcn_core.rig.apt import codec
from lcn_core.rig.apt.codec import MsgId
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.apt.emulator_transports import register_emulator
from lcn_core.rig.apt.kdc101 import Kdc101
from lcn_core.rig.errors import RigCancelled, RigTimeout
from lcn_core.rig.twin import SimulatedRig
from tests.waiting import HANG_S


@pytest.fixture
def twin():
    rig = SimulatedRig(stage=1)
    yield rig
    rig.close()


def positions(rig: SimulatedRig) -> list[float]:
    return [axis.status().position_mm for axis in rig.axes]


@pytest.mark.slow
def test_stop_cancels_queued_fires_and_cuts_the_running_one_short(twin):
    twin.arm().wait()
    fires = [twin.fire(2, 2.0) for _ in range(3)]
    time.sleep(0.3)  # the first is aiming or lit
    twin.stop().wait()
    stopped_at = time.monotonic()
    laser = twin.interlock.laser
    assert not laser.on  # the running pulse ended with the stop's reply, not at its 2 s
    for status in fires:
        with pytest.raises(RigCancelled, match="cancelled by stop"):
            status.wait(HANG_S)
    assert not laser.on and len(laser.pulses) <= 1
    assert all(off <= stopped_at for _, off in laser.pulses)  # no pulse began or lasted after the stop
    assert twin.interlock.state == "armed"  # stop keeps the rig armed
    assert twin.fire(2, 0.05).wait().hit == "middle"  # and the next fire works


@pytest.mark.slow
def test_estop_cancels_queued_moves_nothing_moves_after_and_the_latch_keeps_its_reason(twin):
    twin.arm().wait()
    gotos = [twin.goto(x, 70.0) for x in (80.0, 25.0, 80.0, 25.0)]
    time.sleep(0.2)  # the first long move is under way
    twin.estop("test e-stop").wait()
    after_estop = positions(twin)
    for status in gotos:
        with pytest.raises(RigCancelled, match=r"cancelled by e-stop \(test e-stop\)"):
            status.wait(HANG_S)
    time.sleep(0.5)
    assert positions(twin) == pytest.approx(after_estop, abs=1e-4)  # nothing moved after the reply
    state = twin.state()
    assert state.interlock == "estopped" and state.reason == "test e-stop"  # not "move ended early"
    assert state.last_error is None


def test_disarm_cancels_the_queue_too(twin):
    twin.arm().wait()
    fires = [twin.fire(1, 1.0) for _ in range(2)]
    twin.disarm().wait()
    for status in fires:
        with pytest.raises(RigCancelled, match="cancelled by disarm"):
            status.wait(5)
    assert twin.interlock.state == "disarmed" and not twin.interlock.laser.on


@pytest.mark.slow
def test_a_motor_stop_does_not_wait_behind_a_request_in_progress():
    model = Kdc101Model(Kdc101Config(serial=27000077))
    driver = Kdc101(register_emulator("stop-behind-request", model), name="x", timeout_s=5.0).connect()
    try:
        driver.enable()
        motion = driver.move_to(10.0)

        # a request whose reply never comes holds the request lock for its whole 5 s timeout
        def hold_the_request_lock() -> None:
            with pytest.raises(RigTimeout):
                driver.request(codec.short(MsgId.HW_REQ_INFO), MsgId.MOT_GET_VELPARAMS)

        blocker = threading.Thread(target=hold_the_request_lock)
        blocker.start()
        time.sleep(0.1)
        started = time.perf_counter()
        driver.stop(immediate=True)
        took = time.perf_counter() - started
        blocker.join()
        # behind the request it would take the rest of the 5 s; half of that only catches a hang
        assert took < 2.5, f"stop waited {took:.2f} s behind the request"
        assert motion.done and motion.stopped
    finally:
        driver.close()
