"""How fast the rig answers: fire-leg command to mirror settled, and driver round trips.

1. ``--fires`` fires on the simulated rig (two emulated KDC101s through the real driver, in
   process), alternating the left and right legs so the robot turns in place: the time from the
   ``fire()`` call to both axes reported settled at the leg, p50 and p99. The baseline from the
   same run is the emulated Z812's own motion time for the same moves (its trapezoidal profile at
   2.3 mm/s and 1.5 mm/s^2): the ratio is what the driver, the end-of-move messages and the
   settle check add.
2. ``--seconds`` of status requests (REQ -> GET_DCSTATUSUPDATE) over ``socket://`` to the TCP
   emulator: round trips per second, against the 3 ms write pacing's bound of 333/s.

Final JSON line ``{"fire_to_settled_ms": {"p50": .., "p99": ..}, "round_trips_per_s": ..}``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from benchmarks.smoke import parse_args
from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model
from lcn_core.rig.apt.emulator_transports import Kdc101TcpServer
from lcn_core.rig.apt.kdc101 import PACE_S, Kdc101
from lcn_core.rig.apt.motion_profile import profile_duration
from lcn_core.rig.twin import SimulatedRig


def fire_latencies(fires: int) -> tuple[np.ndarray, np.ndarray]:
    rig = SimulatedRig(stage=1)
    try:
        rig.arm().wait()
        measured, physical = [], []
        for i in range(fires):
            leg = 1 if i % 2 == 0 else 3
            before = [axis.status().position_mm for axis in rig.axes]
            target = rig.steering.to_motor(*rig.observe().leg(leg))
            started = time.perf_counter()
            result = rig.fire(leg, 0.01).wait()
            measured.append((result.settled_at - started) * 1000)
            model_velocity, model_acceleration = 2.3, 1.5
            physical.append(
                max(
                    profile_duration(t - b, model_velocity, model_acceleration)[0]
                    for t, b in zip(target, before, strict=True)
                )
                * 1000
            )
        return np.asarray(measured), np.asarray(physical)
    finally:
        rig.close()


def round_trips(seconds: float) -> float:
    server = Kdc101TcpServer(Kdc101Model(Kdc101Config())).start()
    try:
        with Kdc101(server.url, name="x") as driver:
            count, deadline = 0, time.perf_counter() + seconds
            started = time.perf_counter()
            while time.perf_counter() < deadline:
                driver.status()
                count += 1
            return count / (time.perf_counter() - started)
    finally:
        server.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fires", type=int, default=60)
    parser.add_argument("--seconds", type=float, default=5.0)
    args = parse_args(parser, fires=3, seconds=0.5)

    measured, physical = fire_latencies(args.fires)
    p50, p99 = float(np.percentile(measured, 50)), float(np.percentile(measured, 99))
    base50 = float(np.percentile(physical, 50))
    print(f"fire -> settled over {args.fires} fires: p50 {p50:.1f} ms, p99 {p99:.1f} ms")
    print(f"  the emulated actuators' own motion time: p50 {base50:.1f} ms; ratio p50 {p50 / base50:.2f}")
    rate = round_trips(args.seconds)
    bound = 1 / PACE_S
    print(
        f"driver round trips over socket://: {rate:.0f}/s "
        f"({rate / bound:.2f} of the {bound:.0f}/s pacing bound)"
    )
    print(
        json.dumps(
            {
                "fire_to_settled_ms": {"p50": round(p50, 1), "p99": round(p99, 1)},
                "round_trips_per_s": round(rate, 1),
            }
        )
    )


if __name__ == "__main__":
    main()
