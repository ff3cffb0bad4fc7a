"""Identification: do the 95 % intervals hold the truth? (``lcn_core.identification.fit``)

For three hidden truths (a robot that drifts on every forward move; one weak side leg; big, noisy
turns as the thesis measured on its swimmer), fires 300 legs at random from random poses through
the truth's motion model, identifies the model from those fires, and counts, over ``--seeds``
seeds, the share of 95 % intervals (every mean and sd the truth gives a spread to) that hold the
true value. Goal: >= 90 %. Also prints the held-out log-likelihood per fire of the fit and of the
thesis's stage-4 model (higher is better), and the time one identification takes.

Then (unless ``--skip-training``), for each truth, the controllers a lab could deploy, all
measured on the truth itself (the twin's hidden robot) at 20 and 50 steps: the ``thorough``
preset (what the Identify page trains with) on the model identified from the 300 fires, the same
on 16 plausible robots drawn from the fit's intervals (``model_samples``, one robot per episode)
and on the true model, ``fast`` on the identified model, the oracle's ceiling and its controller
on the identified model, the best greedy threshold, and ``fast`` and ``thorough`` trained on the
thesis's model. Goal: the identified model's policy within 2 pp of the true model's and of the
identified ceiling, and above the greedy rule and the thesis-model policy wherever they fall
short of it.

Prints tables and a final JSON line ``{"coverage": {truth: share, ...}, "overall": share,
"policies": {truth: {controller: {"20": rate, "50": rate}}}, ...}``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.smoke import parse_args
from lcn_core.identification.fires import Fire
from lcn_core.identification.fit import identify
from lcn_core.sim.motion import COMPONENTS, LEGS, MotionModel, normal_model

ROBUST_SAMPLES = 16  # plausible robots drawn from the fit's intervals (the Identify page's choice)
ROBOT_PRESET = "thorough"  # what the Identify page trains an identified robot with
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


def trained_policy(
    model: MotionModel | dict | None, out: Path, model_samples: int = 0, preset: str = ROBOT_PRESET
) -> Any:
    """``preset`` trained through the product's path (a training spec), its best policy; ``model``
    a model or an identified model's JSON (with intervals, for ``model_samples``)."""
    from app.jobs.specs import TrainSpec
    from app.jobs.train import train
    from lcn_core.rl.policies import load_policy

    data = model.to_dict() if isinstance(model, MotionModel) else model
    spec = TrainSpec(preset=preset, model=data, model_samples=model_samples, seed=0)
    train(spec, out)
    return load_policy(out / "policy_best.pt")


def success(policy: Any, truth: MotionModel, episodes: int) -> dict[str, float]:
    from lcn_core.rl.evaluation import evaluate

    measured = evaluate(policy, stage=4, episodes=episodes, max_steps=(20, 50), seed=7, model=truth)
    return {str(limit): result.success_rate for limit, result in measured.items()}


def compare_controllers(episodes: int, work: Path) -> dict[str, dict[str, dict[str, float]]]:
    from lcn_core.rl.oracle import Oracle, OracleSpec
    from lcn_core.rl.policies import GreedyTurnPolicy
    from lcn_core.sim.vector_env import SwimmerVectorEnv

    thesis_policies = {
        preset: trained_policy(None, work / f"thesis-{preset}", preset=preset)
        for preset in ("fast", ROBOT_PRESET)
    }
    table = {}
    for index, (name, truth) in enumerate(TRUTHS.items()):
        found = identify(simulated_fires(truth, 300, np.random.default_rng(100 + index)))
        identified = found.model
        starts, _ = SwimmerVectorEnv(num_envs=episodes, stage=4, model=truth).reset(seed=7)
        robust = trained_policy(found.model_dict(), work / f"robust-{index}", ROBUST_SAMPLES)
        rows = {
            f"identified model, {ROBOT_PRESET}": success(
                trained_policy(identified, work / f"id-{index}"), truth, episodes
            ),
            f"identified, robust ({ROBUST_SAMPLES} plausible)": success(robust, truth, episodes),
            f"true model, {ROBOT_PRESET}": success(
                trained_policy(truth, work / f"true-{index}"), truth, episodes
            ),
            "identified model, fast": success(
                trained_policy(identified, work / f"id-fast-{index}", preset="fast"), truth, episodes
            ),
        }
        ceiling, controller = {}, {}
        for horizon in (20, 50):
            oracle = Oracle(OracleSpec(stage=4, horizon=horizon), model=identified)
            ceiling[str(horizon)] = oracle.ceiling(starts)
            controller[str(horizon)] = success(oracle.policy(), truth, episodes)[str(horizon)]
        rows["oracle ceiling (identified)"] = ceiling
        rows["oracle controller (identified)"] = controller
        greedy = {t: success(GreedyTurnPolicy(t), truth, episodes) for t in (15, 30, 45, 60, 75, 90)}
        best = max(greedy, key=lambda t: greedy[t]["20"])
        rows[f"best greedy ({best} deg)"] = greedy[best]
        for preset, policy in thesis_policies.items():
            rows[f"thesis model, {preset}"] = success(policy, truth, episodes)
        table[name] = rows
        print(f"\n{name}: success on the true robot ({episodes:,} episodes)")
        for controller_name, rates in rows.items():
            print(f"  {controller_name:<36} @20 {rates['20']:7.2%}   @50 {rates['50']:7.2%}")
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--fires", type=int, default=300)
    parser.add_argument("--episodes", type=int, default=50_000, help="evaluation episodes per controller")
    parser.add_argument("--skip-training", action="store_true", help="the interval coverage only")
    args = parse_args(parser, seeds=1, fires=100, episodes=200, skip_training=True)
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
    policies = {}
    if not args.skip_training:
        with tempfile.TemporaryDirectory() as work:
            policies = compare_controllers(args.episodes, Path(work))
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
                "policies": policies,
            }
        )
    )


if __name__ == "__main__":
    main()
