"""Identification: do the 95 % intervals hold the truth? (``lcn_core.identification.fit``)

For three hidden truths (a robot that drifts on every forward move; one weak side leg; big, noisy
turns as the thesis measured on its swimmer), fires 300 legs at random from random poses through
the truth's motion model, identifies the model from those fires, and counts, over ``--seeds``
seeds, the share of 95 % intervals (every mean and sd the truth gives a spread to) that hold the
true value. Goal: >= 90 %. Also prints the held-out log-likelihood per fire of the fit and of the
thesis's stage-4 model (higher is better), and the time one identification takes.

Prints a table and a final JSON line ``{"coverage": {truth: share, ...}, "overall": share, ...}``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from lcn_core.identification.fires import Fire
from lcn_core.identification.fit import identify
from lcn_core.sim.motion import COMPONENTS, LEGS, MotionModel, normal_model

SIDE_STILL = {"advance": (0.0, 0.0), "post_turn_deg": (0.0, 0.0)}
TRUTHS = {
    "drift -25 on forward": normal_model(
        {
            "left": {"pre_turn_deg": (-30.0, 10.0), **SIDE_STILL},
            "middle": {"pre_turn_deg": (0.0, 3.0), "advance": (18.0, 4.0), "post_turn_deg": (-25.0, 5.0)},
            "right": {"pre_turn_deg": (30.0, 10.0), **SIDE_STILL},
        }
    ),
    "weak left leg": normal_model(
        {
            "left": {"pre_turn_deg": (-8.0, 4.0), "advance": (5.0, 1.5), "post_turn_deg": (-2.0, 2.0)},
            "middle": {"pre_turn_deg": (0.0, 2.0), "advance": (20.0, 2.0), "post_turn_deg": (0.0, 3.0)},
            "right": {"pre_turn_deg": (30.0, 8.0), **SIDE_STILL},
        }
    ),
    "big noisy turns": normal_model(
        {
            "left": {"pre_turn_deg": (-80.0, 25.0), **SIDE_STILL},
            "middle": {"pre_turn_deg": (0.0, 5.0), "advance": (20.0, 5.0), "post_turn_deg": (0.0, 10.0)},
            "right": {"pre_turn_deg": (80.0, 25.0), **SIDE_STILL},
        }
    ),
}


def simulated_fires(truth: MotionModel, count: int, rng: np.random.Generator) -> list[Fire]:
    fires = []
    for _ in range(count):
        k = int(rng.integers(1, 4))
        x0, y0, a0 = rng.uniform(100, 400), rng.uniform(100, 400), rng.uniform(-180, 180)
        x1, y1, a1 = truth.move(LEGS[k - 1], np.array([x0]), np.array([y0]), np.array([a0]), rng)
        fires.append(Fire(k, x0, y0, a0, float(x1[0]), float(y1[0]), float(a1[0])))
    return fires


def coverage(truth: MotionModel, fires: list[Fire]) -> tuple[int, int]:
    """(intervals holding the truth, intervals) over every part the truth gives a spread to."""
    found = identify(fires)
    held = total = 0
    for leg in LEGS:
        for part in COMPONENTS:
            true = truth.leg(leg).component(part)
            fit = found.legs[leg][part]
            if true.sd == 0.0 or not fit.determined:
                continue
            for (low, high), value in ((fit.mean_ci95, true.mean), (fit.sd_ci95, true.sd)):
                held += low <= value <= high
                total += 1
    return held, total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--fires", type=int, default=300)
    args = parser.parse_args()
    shares, logliks, seconds = {}, {}, []
    print(f"{'truth':<22} {'intervals':>9} {'hold truth':>10} {'held-out loglik: fit':>21} {'thesis':>8}")
    for name, truth in TRUTHS.items():
        held = total = 0
        fit_ll, thesis_ll = [], []
        for seed in range(args.seeds):
            fires = simulated_fires(truth, args.fires, np.random.default_rng(seed))
            started = time.perf_counter()
            found = identify(fires)
            seconds.append(time.perf_counter() - started)
            fit_ll.append(found.heldout_loglik["model"])
            thesis_ll.append(found.heldout_loglik["thesis"])
            h, t = coverage(truth, fires)
            held, total = held + h, total + t
        shares[name] = held / total
        logliks[name] = {"fit": float(np.mean(fit_ll)), "thesis": float(np.mean(thesis_ll))}
        print(
            f"{name:<22} {total:>9} {held / total:>10.1%} {logliks[name]['fit']:>21.2f} "
            f"{logliks[name]['thesis']:>8.2f}"
        )
    overall = sum(shares.values()) / len(shares)
    took = float(np.median(seconds) * 1000)
    print(f"overall {overall:.1%} (goal >= 90 %); one identification of {args.fires} fires: {took:.1f} ms")
    print(
        json.dumps(
            {
                "coverage": shares,
                "overall": overall,
                "heldout_loglik": logliks,
                "fires": args.fires,
                "seeds": args.seeds,
                "identify_ms": took,
            }
        )
    )


if __name__ == "__main__":
    main()
