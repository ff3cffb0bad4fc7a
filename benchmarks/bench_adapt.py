"""A robot that changes: does the estimator notice, how soon, and how often does it cry wolf?
(``lcn_core.identification.online``, ``lcn_core.sim.schedule``; docs/adaptation.md).

The robot (``BASE``: side legs that turn by -30 / +30 degrees, sd 10; a middle leg that advances
20 units, sd 2, and turns after by 0, sd 5) is fired at random legs from random poses through its
motion schedule, and every fire goes to the online estimator, which compares it with the model
identified from the robot's first ``--warmup`` fires (the model in use; fit by
``lcn_core.identification.fit.identify``), as a deployed closed loop would.

1. **False alarms**: a robot that does not change, ``--static-fires`` fires over several seeds:
   alarms per 1,000 fires, for each CUSUM threshold h in the sweep (goal <= 1 per 1,000).
2. **Delays**: the changing truths, over 600 fires after the warm-up (each
   drawn ``--seeds`` times): fatigue (the middle leg's advance 20 -> 12 over 400 fires), a
   damaged leg (the left leg's turn -30 -> -10 at fire 200), warming (the middle leg's turn after
   0 -> -25 over 300 fires), and one of ours, a torn leg (the left leg's turn -30 -> +10 at fire
   200: it turns the wrong way, which no static plan works around): whether the right leg and
   part raised the first alarm, the delay from the change's start to it, the estimated change
   point, and alarms on parts that did not change.
3. **Forgetting**: the left turn's estimate error for each half-life, against the estimate that
   never forgets: after the step (fires 250-600; how soon it follows) and on the robot that does
   not change (how much it wanders).

4. **The oracle's solve** at each of ``--horizons``, in the same run: the dense reference
   (double precision, both sweeps: the solve before), the fast solver with both sweeps, and the
   adaptive loop's re-plan (the policy's sweep only) cold (an advance changed: its operator
   built) and warm (a turn changed: the operator cached). Goals: a re-plan < 0.5 s at 20 steps,
   < 5 s at 200.
5. **The adaptive loop**: each changing truth deployed for ``--deploy-fires`` fires after the
   warm-up (consecutive stage-4 episodes to random targets, 20 steps, each from where the last
   ended, as a deployed robot swims on: ``--from-the-start`` puts it back at stage 4's start
   every episode instead), ``--deploy-seeds`` times,
   by the static policy (``thorough`` trained by DQN on the first identification, as the
   Identify page's *Train on this model* trains it, once per seed: the first identification is
   the same for every truth), the oracle on the first identification (static), the adaptive
   oracle (re-plans on the estimate at each alarm, swapped in before the next step), and the
   clairvoyant (the oracle on the true current robot, re-solved every 25 fires): success over
   the deployment and in windows of 50 fires, and for a step change the fires until the adaptive
   loop's window is back within 5 pp of the clairvoyant's (goals: within 3 pp over the
   deployment, back within 50 fires; the static controllers at least 10 pp below on a damage).

    python -m benchmarks.bench_adapt            # full
    python -m benchmarks.bench_adapt --smoke    # seconds
    # more deployment seeds on several cores: each run its own seeds, then their counts as one
    python -m benchmarks.bench_adapt --deployment-only --deploy-seeds 9 --counts-out a.json &
    python -m benchmarks.bench_adapt --deployment-only --deploy-seeds 9 --first-deploy-seed 9 \
        --counts-out b.json
    python -m benchmarks.bench_adapt --combine a.json b.json
"""

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from benchmarks.smoke import parse_args
from lcn_core.identification.fires import Fire
from lcn_core.identification.fit import identify
from lcn_core.identification.online import CUSUM_H, OnlineEstimator
from lcn_core.sim import dynamics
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
        "torn leg": (  # not the issue's: a damage the static controllers cannot work around
            MotionSchedule(BASE, (Change("left", "pre_turn_deg", "mean", "step", start + 200, 10.0),)),
            ("left", "pre_turn_deg"),
            start + 200,
        ),
    }


STEP_TRUTHS = ("damaged leg", "torn leg")  # a change at one fire: how soon the loop is back
RECOVERED_PP = 5.0  # "back": a window's success within this of the clairvoyant's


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


CONTROLLERS = ("static policy", "static oracle", "adaptive oracle", "clairvoyant")
_static_policies: dict[int, object] = {}  # per seed: the first identification is the same for every truth


def static_policy(seed: int, first, episodes: int | None):
    """The policy the Identify page's *Train on this model* trains on the first identification
    (``thorough``, through the product's training path; ``episodes``: one stage-4 stage of that
    many instead of the preset's budget), once per seed."""
    import tempfile
    from pathlib import Path

    from app.jobs.specs import TrainSpec
    from app.jobs.train import train
    from benchmarks.bench_identify import ROBOT_PRESET
    from lcn_core.rl.policies import load_policy

    if seed not in _static_policies:
        budget = {} if episodes is None else {"stage": 4, "episodes": episodes}
        with tempfile.TemporaryDirectory() as folder:
            train(TrainSpec(preset=ROBOT_PRESET, model=first.to_dict(), seed=seed, **budget), Path(folder))
            _static_policies[seed] = load_policy(Path(folder) / "policy_best.pt")
    return _static_policies[seed]


WINDOW_FIRES = 50
CLAIRVOYANT_EVERY = 25  # fires between the clairvoyant's re-solves on the true current robot


def deployment(
    schedule: MotionSchedule,
    controller: str,
    seed: int,
    warmup: int,
    fires: int,
    horizon: int,
    training_episodes: int | None = None,
    consecutive: bool = True,
):
    """One deployment after the warm-up: episodes to random targets (``horizon`` steps) until
    ``fires`` more fires, the robot moving by ``schedule`` at each fire. ``consecutive``: each
    episode starts where the last ended, as a deployed robot does (nobody puts it back), unless
    that is beyond the wall or already at the new target (then stage 4's start); False: every
    episode from stage 4's start. Returns the episodes (the fire each began at, success), the
    swaps and the solve times."""
    from lcn_core.identification.fit import identify
    from lcn_core.rl.acting import choose
    from lcn_core.rl.adaptive import AdaptiveOracle
    from lcn_core.rl.oracle import Oracle, OracleSpec
    from lcn_core.sim.env import SwimmerEnv
    from lcn_core.sim.targets import RandomTargets

    spec = OracleSpec(stage=4, horizon=horizon)
    first = identify(fires_of(schedule, warmup, np.random.default_rng(400 + seed))).model
    solves = []

    def solve(model):
        started = time.perf_counter()
        oracle = Oracle(spec, model=model, ceiling=False)
        solves.append(time.perf_counter() - started)
        return oracle.policy()

    env = SwimmerEnv(stage=4, model=schedule)
    env.fires = warmup  # the explore run's fires aged the robot first
    adaptive = AdaptiveOracle(first, spec, background=False) if controller == "adaptive oracle" else None
    if controller == "static policy":
        policy = static_policy(seed, first, training_episodes)
    else:
        policy = adaptive or solve(first if controller == "static oracle" else schedule.model_at(warmup))
    solved_at = warmup
    targets = RandomTargets().sample(np.random.default_rng(500 + seed), 10_000, env.config.params)
    episodes = []
    ended_at = None  # where the last episode left the robot
    for episode in range(len(targets)):
        if env.fires >= warmup + fires:
            break
        obs, _ = env.reset(seed=seed * 100_000 + episode, options={"target": tuple(targets[episode])})
        if consecutive and ended_at is not None:
            x, y, a = ended_at
            d = math.dist((x, y), targets[episode])
            if dynamics.outcome(x, y, d, env.config) == dynamics.OUTCOME_NONE:
                obs = env.place(x, y, a)
        began, reached = env.fires, False
        for step in range(horizon):
            if controller == "clairvoyant" and env.fires - solved_at >= CLAIRVOYANT_EVERY:
                policy, solved_at = solve(schedule.model_at(env.fires)), env.fires
            action = int(choose(policy, obs[None, :], step)[0])
            x0, y0, a0 = env.pose
            obs, _, terminated, _, info = env.step(action)
            if adaptive is not None:
                adaptive.observe(Fire(action + 1, x0, y0, a0, *env.pose))
            if terminated:
                reached = info["termination"] == "target"
                break
        episodes.append((began - warmup, reached))
        ended_at = env.pose
    if adaptive is not None:
        solves.append(float("nan"))  # the adaptive loop's own solves are timed below
    return episodes, (adaptive.swaps if adaptive else []), solves


def adaptive_loop(
    seeds: int,
    warmup: int,
    fires: int,
    horizon: int,
    training_episodes: int | None = None,
    consecutive: bool = True,
    first_seed: int = 0,
    only: tuple[str, ...] = (),
) -> dict[str, dict]:
    """Per changing truth (``only`` these, when named) and controller, the deployment's counts in
    windows of 50 fires (episodes that reached their target, episodes) and the adaptive loop's
    swaps, for seeds ``first_seed`` on: :func:`summarised` makes the figures; counts of other
    seeds add to them."""
    out: dict[str, dict] = {}
    for name, (schedule, _, start) in truths(warmup).items():
        if only and name not in only:
            continue
        row: dict = {"change_starts_at_fire": start - warmup, "seeds": seeds}
        for controller in CONTROLLERS:
            windows = np.zeros((fires // WINDOW_FIRES, 2))
            swaps = []
            for seed in range(first_seed, first_seed + seeds):
                episodes, swapped, _ = deployment(
                    schedule, controller, seed, warmup, fires, horizon, training_episodes, consecutive
                )
                for began, reached in episodes:
                    w = min(began // WINDOW_FIRES, len(windows) - 1)
                    windows[w] += (reached, 1)
                swaps += [s.fire for s in swapped]  # the estimator counts the deployment's fires
            row[controller] = {"windows": windows.astype(int).tolist(), "swaps_at_fire": sorted(swaps)}
        out[name] = row
    return out


def combined(*counts: dict[str, dict]) -> dict[str, dict]:
    """Counts of several runs (other seeds) as one."""
    out = json.loads(json.dumps(counts[0]))
    for more in counts[1:]:
        for name, row in more.items():
            out[name]["seeds"] += row["seeds"]
            for controller in CONTROLLERS:
                mine = out[name][controller]
                mine["windows"] = (np.array(mine["windows"]) + np.array(row[controller]["windows"])).tolist()
                mine["swaps_at_fire"] = sorted(mine["swaps_at_fire"] + row[controller]["swaps_at_fire"])
    return out


def summarised(counts: dict[str, dict]) -> dict[str, dict]:
    """Success over the deployment and by window, per truth and controller, from the counts."""
    out: dict[str, dict] = {}
    for name, counted in counts.items():
        row: dict = {"change_starts_at_fire": counted["change_starts_at_fire"], "seeds": counted["seeds"]}
        changed = -(-counted["change_starts_at_fire"] // WINDOW_FIRES)  # the first window wholly after
        for controller in CONTROLLERS:
            windows = np.array(counted[controller]["windows"], float)
            rates = windows[:, 0] / np.maximum(windows[:, 1], 1)
            after = windows[changed:].sum(axis=0)
            row[controller] = {
                "success": round(float(windows[:, 0].sum() / windows[:, 1].sum()), 4),
                "success_after_change": round(float(after[0] / after[1]), 4) if after[1] else None,
                "by_window": [round(float(r), 3) for r in rates],
                "episodes": int(windows[:, 1].sum()),
                **(
                    {"swaps_at_fire": counted[controller]["swaps_at_fire"]}
                    if controller == "adaptive oracle"
                    else {}
                ),
            }
        if name in STEP_TRUTHS:
            row["back_within_5pp_after_fires"] = recovered_after(row, counted["change_starts_at_fire"])
        out[name] = row
    return out


def recovered_after(row: dict[str, dict], step_fire: int) -> int | None:
    """Fires from the step to the start of the first window of 50 (the first wholly after the
    step) whose adaptive success is within :data:`RECOVERED_PP` of the clairvoyant's; None:
    never in the deployment."""
    adaptive, clairvoyant = row["adaptive oracle"]["by_window"], row["clairvoyant"]["by_window"]
    first = -(-step_fire // WINDOW_FIRES)
    for w in range(first, len(adaptive)):
        if 100 * (clairvoyant[w] - adaptive[w]) <= RECOVERED_PP:
            return w * WINDOW_FIRES - step_fire
    return None


def solve_times(horizons: tuple[int, ...]) -> dict[str, dict[str, float]]:
    """The oracle's solve on a robot whose parts are normals (9 quadrature advances), in the same
    run: the dense reference (both sweeps, double precision, what a solve cost before); the fast
    solve with both sweeps, cold (its advance operator built); and the re-plan the adaptive loop
    runs (the policy's sweep only), cold (a changed advance: fatigue) and warm (a changed turn:
    the advance's operator cached)."""
    from dataclasses import replace

    from lcn_core.rl.oracle import Oracle, OracleSpec, forget_advances
    from lcn_core.sim.motion import Distribution

    turned = replace(BASE, left=replace(BASE.left, pre_turn_deg=Distribution.normal(-10.0, 10.0)))

    def timed(model, cold: bool, **options) -> float:
        if cold:
            forget_advances()
        started = time.perf_counter()
        Oracle(OracleSpec(stage=4, horizon=horizon), model=model, **options)
        return round(time.perf_counter() - started, 3)

    out = {}
    Oracle(OracleSpec(stage=4, horizon=2), model=BASE)  # the first solve's imports, not timed
    for horizon in horizons:
        row = {
            "dense reference": timed(BASE, cold=True, fast=False),
            "fast": timed(BASE, cold=True),
            "re-plan, advance changed": timed(BASE, cold=True, ceiling=False),
            "re-plan, turn changed": timed(turned, cold=False, ceiling=False),
        }
        row["speed-up"] = round(row["dense reference"] / row["re-plan, advance changed"], 2)
        out[str(horizon)] = row
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--static-fires", type=int, default=10_000)
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=300)
    parser.add_argument("--deploy-seeds", type=int, default=6)
    parser.add_argument("--deploy-fires", type=int, default=600)
    parser.add_argument("--horizons", type=int, nargs="+", default=[20, 200])
    parser.add_argument("--deploy-horizon", type=int, default=20, help="the episodes' step limit")
    parser.add_argument(
        "--from-the-start",
        action="store_true",
        help="every deployment episode from stage 4's start (the robot put back), not where the last ended",
    )
    parser.add_argument("--first-deploy-seed", type=int, default=0, help="the deployment's seeds start here")
    parser.add_argument(
        "--deployment-only", action="store_true", help="the deployment alone (no detection, no solve times)"
    )
    parser.add_argument(
        "--truths", nargs="+", choices=list(truths(0)), help="deploy only these truths (default: all)"
    )
    parser.add_argument("--counts-out", type=Path, help="write the deployment's counts here (for --combine)")
    parser.add_argument(
        "--combine",
        nargs="+",
        metavar="COUNTS",
        help="the deployment's figures from the counts of several runs",
    )
    parser.add_argument(
        "--training-episodes",
        type=int,
        default=None,
        help="the static policy's training: one stage-4 stage of this many (default: the preset's)",
    )
    args = parse_args(
        parser,
        static_fires=300,
        seeds=2,
        warmup=150,
        deploy_seeds=1,
        deploy_fires=60,
        horizons=[5],
        deploy_horizon=5,
        training_episodes=20,
        truths=["damaged leg"],
    )
    started = time.perf_counter()
    result: dict = {}
    if args.combine:
        counts = combined(*(json.loads(Path(f).read_text()) for f in args.combine))
    else:
        if not args.deployment_only:
            result.update(detection_and_solves(args))
        counts = adaptive_loop(
            args.deploy_seeds,
            args.warmup,
            args.deploy_fires,
            args.deploy_horizon,
            args.training_episodes,
            not args.from_the_start,
            args.first_deploy_seed,
            tuple(args.truths or ()),
        )
        if args.counts_out:
            args.counts_out.write_text(json.dumps(counts))
    loop = summarised(counts)
    for name, row in loop.items():
        print(
            f"{name} ({row['seeds']} seeds): "
            + "; ".join(f"{c} {row[c]['success']:.1%}" for c in CONTROLLERS)
        )
        if row[CONTROLLERS[0]]["success_after_change"] is not None:
            print(
                f"    from fire {row['change_starts_at_fire']} on (the windows after the change starts): "
                + "; ".join(f"{c} {row[c]['success_after_change']:.1%}" for c in CONTROLLERS)
            )
        for c in CONTROLLERS:
            print(f"    {c:>15} by 50 fires: {row[c]['by_window']}")
        print(f"    adaptive swaps at fire: {row['adaptive oracle']['swaps_at_fire']}")
        if name in STEP_TRUTHS:
            print(
                f"    adaptive back within {RECOVERED_PP:g} pp of the clairvoyant (a window of "
                f"{WINDOW_FIRES}) {row['back_within_5pp_after_fires']} fires after the step"
            )
    result.update({"deployment": loop, "seconds": round(time.perf_counter() - started, 1)})
    print(json.dumps(result))


def detection_and_solves(args: argparse.Namespace) -> dict:
    """The detector's false alarms and delays, the forgetting's error, the oracle's solve times."""
    alarms = false_alarms(args.static_fires, max(args.seeds // 4, 1), args.warmup)
    print(f"false alarms per 1,000 fires on a robot that does not change, by CUSUM threshold h: {alarms}")
    found = delays(args.seeds, args.warmup, CUSUM_H)
    for name, row in found.items():
        print(f"{name:>12} (h = {CUSUM_H:g}): {row}")
    errors = forgetting(max(args.seeds // 4, 1), args.warmup)
    print(f"left turn's estimate error (deg), by half-life in fires: {errors}")
    times = solve_times(tuple(args.horizons))
    print(f"the oracle's solve (s), a robot of normal parts, by horizon: {times}")
    return {
        "oracle_solve_s": times,
        "false_alarms_per_1000": alarms,
        "h": CUSUM_H,
        "delays": found,
        "estimate_error_by_half_life": errors,
    }


if __name__ == "__main__":
    main()
