"""A robot that changes: does the estimator notice, how soon, and how often does it cry wolf?
(``lcn_core.identification.online``, ``lcn_core.sim.schedule``; docs/adaptation.md).

The robot (``BASE``: side legs that turn by -30 / +30 degrees, sd 10; a middle leg that advances
20 units, sd 2, and turns after by 0, sd 5) is fired at random legs from random poses through its
motion schedule, and every fire goes to the online estimator, which compares it with the model
identified from the robot's first ``--warmup`` fires (the model in use; fit by
``lcn_core.identification.fit.identify``), as a deployed closed loop would.

1. **False alarms**: a robot that does not change, ``--static-fires`` fires over several seeds:
   alarms per 1,000 fires, for each CUSUM threshold h in the sweep (goal <= 1 per 1,000).
2. **Delays**: the three changing truths of the issue, over 600 fires after the warm-up (each
   drawn ``--seeds`` times): fatigue (the middle leg's advance 20 -> 12 over 400 fires), a
   damaged leg (the left leg's turn -30 -> -10 at fire 200), warming (the middle leg's turn after
   0 -> -25 over 300 fires): whether the right leg and part raised the first alarm, the delay from
   the change's start to it, the estimated change point, and alarms on parts that did not change.
3. **Forgetting**: the left turn's estimate error for each half-life, against the estimate that
   never forgets: after the step (fires 250-600; how soon it follows) and on the robot that does
   not change (how much it wanders).

Re-planning on an alarm (the oracle re-solved, the controller swapped) is not measured here yet.

    python -m benchmarks.bench_adapt            # full
    python -m benchmarks.bench_adapt --smoke    # seconds
"""

import argparse
import json
import time

import numpy as np

from benchmarks.smoke import parse_args
from lcn_core.identification.fires import Fire
from lcn_core.identification.fit import identify
from lcn_core.identification.online import CUSUM_H, OnlineEstimator
from lcn_core.sim.motion import LEGS, normal_model
from lcn_core.sim.schedule import Change, MotionSchedule

SIDE_STILL = {"advance": (0.0, 0.0), "post_turn_deg": (0.0, 0.0)}
BASE = normal_model(
    {
        "left": {"pre_turn_deg": (-30.0, 10.0), **SIDE_STILL},
        "middle": {"pre_turn_deg": (0.0, 3.0), "advance": (20.0, 2.0), "post_turn_deg": (0.0, 5.0)},
        "right": {"pre_turn_deg": (30.0, 10.0), **SIDE_STILL},
    }
)
THRESHOLDS = (5.0, 6.0, 7.0, 8.0, 10.0)
HALF_LIVES = (25.0, 50.0, 100.0, 1e9)  # 1e9: never forgets


def truths(warmup: int) -> dict[str, tuple[MotionSchedule, tuple[str, str], int]]:
    """Each changing truth, the part that changes, and the fire its change starts at."""
    start = warmup
    return {
        "fatigue": (
            MotionSchedule(BASE, (Change("middle", "advance", "mean", "linear", start, 12.0, start + 400),)),
            ("middle", "advance"),
            start,
        ),
        "damaged leg": (
            MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", start + 200, -10.0),)),
            ("left", "pre_turn_deg"),
            start + 200,
        ),
        "warming": (
            MotionSchedule(
                BASE, (Change("middle", "post_turn_deg", "mean", "linear", start, -25.0, start + 300),)
            ),
            ("middle", "post_turn_deg"),
            start,
        ),
    }


def fires_of(schedule: MotionSchedule, count: int, rng: np.random.Generator) -> list[Fire]:
    """``count`` fires of random legs from random poses, fire i moving by ``model_at(i)``."""
    fires = []
    for i in range(count):
        model = schedule.model_at(i)
        k = int(rng.integers(1, 4))
        x0, y0, a0 = rng.uniform(100, 400), rng.uniform(100, 400), rng.uniform(-180, 180)
        x1, y1, a1 = model.move(LEGS[k - 1], np.array([x0]), np.array([y0]), np.array([a0]), rng)
        fires.append(Fire(k, x0, y0, a0, float(x1[0]), float(y1[0]), float(a1[0])))
    return fires


def deployed(fires: list[Fire], warmup: int, h: float, half_life: float = 50.0) -> OnlineEstimator:
    """The estimator against the model identified from the first ``warmup`` fires, fed the rest."""
    estimator = OnlineEstimator(identify(fires[:warmup]).model, half_life=half_life, h=h)
    for fire in fires[warmup:]:
        estimator.observe(fire)
    return estimator


def false_alarms(fires_per_seed: int, seeds: int, warmup: int) -> dict[str, float]:
    static = MotionSchedule(BASE, ())
    runs = [fires_of(static, warmup + fires_per_seed, np.random.default_rng(100 + s)) for s in range(seeds)]
    out = {}
    for h in THRESHOLDS:
        alarms = sum(len(deployed(fires, warmup, h).alarms) for fires in runs)
        out[f"{h:g}"] = round(1000.0 * alarms / (fires_per_seed * seeds), 3)
    return out


def delays(seeds: int, warmup: int, h: float) -> dict[str, dict]:
    out = {}
    for name, (schedule, changed, start) in truths(warmup).items():
        right, delay, began, others = 0, [], [], 0
        for seed in range(seeds):
            fires = fires_of(schedule, warmup + 600, np.random.default_rng(200 + seed))
            alarms = deployed(fires, warmup, h).alarms
            mine = [a for a in alarms if (a.leg, a.part) == changed]
            others += len(alarms) - len(mine)
            if alarms and (alarms[0].leg, alarms[0].part) == changed:
                right += 1
            if mine:
                delay.append(mine[0].fire + warmup - start)
                began.append(mine[0].began + warmup - start)
        out[name] = {
            "first_alarm_right": f"{right}/{seeds}",
            "detected": f"{len(delay)}/{seeds}",
            "delay_fires_median": float(np.median(delay)) if delay else None,
            "delay_fires_max": int(max(delay)) if delay else None,
            "change_point_error_median": float(np.median(began)) if began else None,
            "alarms_elsewhere": others,
        }
    return out


def forgetting(seeds: int, warmup: int) -> dict[str, dict[str, float]]:
    """The left turn's estimate error (deg): after the damaged leg's step (fires 250-600 after the
    warm-up, the step at 200: how soon it follows), and on the robot that does not change (how
    much it wanders): the trade-off a half-life makes."""
    damaged, _, _ = truths(warmup)["damaged leg"]
    cases = {"after the step": (damaged, -10.0), "unchanging": (MotionSchedule(BASE, ()), -30.0)}
    out: dict[str, dict[str, float]] = {}
    for case, (schedule, truth) in cases.items():
        for half_life in HALF_LIVES:
            errors = []
            for seed in range(seeds):
                fires = fires_of(schedule, warmup + 600, np.random.default_rng(300 + seed))
                estimator = OnlineEstimator(identify(fires[:warmup]).model, half_life=half_life, h=1e9)
                for i, fire in enumerate(fires[warmup:]):
                    estimator.observe(fire)
                    if i >= 250 and fire.leg == 1:
                        errors.append(abs(estimator.estimates["left", "pre_turn_deg"].mean - truth))
            label = "never" if half_life >= 1e9 else f"{half_life:g}"
            out.setdefault(label, {})[case] = round(float(np.mean(errors)), 3)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--static-fires", type=int, default=10_000)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=300)
    args = parse_args(parser, static_fires=300, seeds=2, warmup=150)
    started = time.perf_counter()
    alarms = false_alarms(args.static_fires, max(args.seeds // 4, 1), args.warmup)
    print(f"false alarms per 1,000 fires on a robot that does not change, by CUSUM threshold h: {alarms}")
    found = delays(args.seeds, args.warmup, CUSUM_H)
    for name, row in found.items():
        print(f"{name:>12} (h = {CUSUM_H:g}): {row}")
    errors = forgetting(max(args.seeds // 4, 1), args.warmup)
    print(f"left turn's estimate error (deg), by half-life in fires: {errors}")
    result = {
        "false_alarms_per_1000": alarms,
        "h": CUSUM_H,
        "delays": found,
        "estimate_error_by_half_life": errors,
        "seconds": round(time.perf_counter() - started, 1),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
