"""The ``lcn`` command.

Bad arguments exit with code 2 and a message naming the argument (argparse's convention, and the
same for a :class:`~lcn_core.errors.ConfigError` raised by the library).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from app.db.statuses import RUN_STATUSES
from lcn_core.budgets import EVAL_EPISODES
from lcn_core.errors import ConfigError
from lcn_core.sim.rewards import REWARD_PRESETS


def _serve(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.db.session import open_registry
    from app.main import create_app
    from app.server import serve

    overrides = {k: v for k, v in (("host", args.host), ("port", args.port)) if v is not None}
    settings = Settings(**overrides)
    if not settings.is_loopback():
        print(
            f"warning: listening on {settings.host}, so other computers can reach this dashboard; "
            "anyone with the token can drive the rig",
            file=sys.stderr,
        )
        if settings.token is None:
            print(
                "lcn serve: refusing to listen beyond this computer without a token you chose: "
                "set LCN_TOKEN (16+ characters) and LCN_ALLOWED_HOSTS (the names clients use)",
                file=sys.stderr,
            )
            return 2
    if settings.executor == "ray":
        from app.jobs.ray_executor import require_ray

        require_ray()  # a missing extra: one clear line, before uvicorn
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    open_registry(settings)[0].dispose()  # an unreachable registry: one clear line, before uvicorn
    app = create_app(settings)
    shown = "127.0.0.1" if settings.host in ("0.0.0.0", "::", "") else settings.host
    shown = f"[{shown}]" if ":" in shown else shown
    token = app.state.credentials.token
    print(f"lcn-lab dashboard (data in {settings.data_dir.resolve()})")
    print(f"    open http://{shown}:{settings.port}/?token={token}", flush=True)
    serve(app, settings.host, settings.port)  # a signal makes the rig safe first (app/server.py)
    return 0


def _sim(args: argparse.Namespace) -> int:
    from lcn_core.sim.rollout import run_random_episodes

    summary = run_random_episodes(
        stage=args.stage,
        episodes=args.episodes,
        max_steps=args.max_steps,
        seed=args.seed,
        reward=args.reward,
        forward_noise=args.forward_noise,
        target=tuple(args.target) if args.target else None,
        render_path=args.render,
    )
    print(summary.table())
    if args.render:
        print(f"trajectory of the first episode drawn to {args.render}")
    return 0


def _train(args: argparse.Namespace) -> int:
    from datetime import datetime
    from pathlib import Path

    from app.config import Settings
    from app.jobs.spec import resolved_config
    from app.recorded_training import RecordedTraining
    from lcn_core.errors import require_int
    from lcn_core.rl.config import preset_reward, resolve_preset
    from lcn_core.rl.curriculum import resolve_curriculum, single_stage, with_reward
    from lcn_core.rl.training_run import run_training

    config = resolve_preset(args.preset)
    if args.curriculum and args.stage:
        raise ConfigError("curriculum", "give either --curriculum or --stage, not both")
    if args.stage:
        steps = args.steps if args.steps is not None or args.episodes is not None else 200_000
        curriculum = single_stage(args.stage, args.episodes, steps, reward=preset_reward(args.preset))
    else:
        if args.episodes is not None or args.steps is not None:
            raise ConfigError(
                "budget", "--episodes/--steps go with --stage; a curriculum sets its own budgets"
            )
        curriculum = resolve_curriculum(args.curriculum or args.preset)
    if args.reward is not None:
        curriculum = with_reward(curriculum, args.reward)
    require_int("eval_every", args.eval_every, low=1)
    settings = Settings()
    run_config = {
        "preset": args.preset,
        "curriculum": curriculum.name,
        "seed": args.seed,
        "resume": args.resume,
        "resolved": resolved_config(config, curriculum),
    }
    recorded = None if args.no_registry else RecordedTraining.start(settings, curriculum.name, run_config)
    if args.out:
        out = Path(args.out)
    elif recorded:
        out = settings.run_dir(recorded.run_id)
    else:
        out = settings.data_dir / "runs" / datetime.now().strftime("train-%Y%m%d-%H%M%S")
    where = f" (registry run {recorded.run_id})" if recorded else ""
    print(
        f"training preset {args.preset!r}, curriculum {curriculum.name!r}, seed {args.seed} -> {out}{where}"
    )
    try:
        summary = run_training(
            config,
            curriculum,
            out,
            seed=args.seed,
            resume=args.resume,
            eval_every=args.eval_every,
            eval_episodes=args.eval_episodes,
            progress=not args.quiet,
            extra_callbacks=[recorded.recorder] if recorded else None,
        )
    except BaseException as error:
        if recorded:
            recorded.fail(error)
        raise
    if recorded:
        recorded.finish(summary, settings.data_dir)
    print(summary.table())
    if summary.interrupted:
        print(f"interrupted: resume with --resume {out / 'checkpoint.pt'}")
        return 130
    return 0


def _eval(args: argparse.Namespace) -> int:
    from lcn_core.rl.evaluation import evaluate, format_results
    from lcn_core.rl.policies import resolve_policy

    rows = {}
    for limit in args.max_steps:
        policy = resolve_policy(args.policy, args.stage, limit, args.forward_noise)
        rows.setdefault(args.policy, {}).update(
            evaluate(
                policy,
                stage=args.stage,
                target=tuple(args.target) if args.target else args.schedule,
                episodes=args.episodes,
                max_steps=limit,
                seed=args.seed,
                forward_noise=args.forward_noise,
            )
        )
    print(format_results(rows))
    return 0


def _oracle(args: argparse.Namespace) -> int:
    from lcn_core.rl.evaluation import evaluate, format_results
    from lcn_core.rl.oracle import Oracle, OracleSpec
    from lcn_core.rl.policies import GreedyTurnPolicy, save_policy
    from lcn_core.sim.vector_env import SwimmerVectorEnv

    spec = OracleSpec(stage=args.stage, horizon=args.max_steps, forward_noise=args.forward_noise)
    oracle = Oracle(spec)
    starts, _ = SwimmerVectorEnv(
        num_envs=args.episodes, stage=args.stage, forward_noise=args.forward_noise
    ).reset(seed=args.seed)
    ceiling = oracle.ceiling(starts)
    policy = oracle.policy(ceiling)
    print(f"stage {args.stage}, {args.max_steps} steps, forward noise {args.forward_noise!r}")
    print(f"success ceiling (boundary ignored, so an upper bound): {ceiling:.2%}")
    rows = {
        "oracle": evaluate(
            policy,
            stage=args.stage,
            episodes=args.episodes,
            max_steps=args.max_steps,
            seed=args.seed,
            forward_noise=args.forward_noise,
        ),
        "greedy:45": evaluate(
            GreedyTurnPolicy(45),
            stage=args.stage,
            episodes=args.episodes,
            max_steps=args.max_steps,
            seed=args.seed,
            forward_noise=args.forward_noise,
        ),
    }
    print(format_results(rows))
    if args.out:
        print(f"oracle policy written to {save_policy(policy, args.out)}")
    return 0


def _db(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.db import migrate
    from app.db.engine import check_connection, make_engine

    engine = make_engine(Settings().resolved_database_url())
    check_connection(engine)
    if args.action == "upgrade":
        migrate.upgrade(engine)
    elif args.action == "downgrade":
        migrate.downgrade(engine, "base")
    where = engine.url.render_as_string(hide_password=True)
    current, head = migrate.current_revision(engine), migrate.head_revision(engine)
    print(f"registry {where} at revision {current} (head {head})")
    return 0


def _console(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.console import run_console
    from lcn_core.errors import require_range

    settings = Settings()
    token = args.token or (settings.token.get_secret_value() if settings.token else None)
    if token is None:
        path = settings.data_dir / "token"
        if not path.is_file():
            raise ConfigError(
                "token", f"give --token, set LCN_TOKEN, or start the server once so {path} exists"
            )
        token = path.read_text().strip()
    require_range("duration", args.duration, 0, 10, low_open=True)
    require_range("jog", args.jog, 0, 10, low_open=True)
    url = args.url or f"http://127.0.0.1:{settings.port}"
    return run_console(url, token, args.holder, args.duration, args.jog)


def _emulator(args: argparse.Namespace) -> int:
    import time

    from lcn_core.errors import require_int

    require_int("port", args.port, low=0, high=65535)
    if args.device == "kdc101":
        from lcn_core.rig.apt.emulator import Kdc101Config, Kdc101Model, Kdc101TcpServer

        require_int("serial", args.serial, low=27_000_000, high=27_999_999)
        server = Kdc101TcpServer(Kdc101Model(Kdc101Config(serial=args.serial)), args.host, args.port).start()
        what = f"KDC101 emulator (serial {args.serial})"
    else:
        from lcn_core.rig.shutter.emulator import LineTcpServer
        from lcn_core.rig.shutter.line_model import LineLaserModel
        from lcn_core.rig.shutter.sc10_model import Sc10Model

        model = Sc10Model() if args.device == "sc10" else LineLaserModel()
        server = LineTcpServer(model, args.host, args.port).start()
        what = "SC10 shutter controller emulator" if args.device == "sc10" else "line-protocol laser emulator"
    print(f"{what} at {server.url}; Ctrl-C stops it", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    return 0


def _vision(args: argparse.Namespace) -> int:
    import cv2

    from lcn_core.vision.calibration import calibrate
    from lcn_core.vision.sources import OpenCVSource, grab

    if args.camera is not None:
        source = OpenCVSource(int(args.camera) if args.camera.isdigit() else args.camera)
        try:
            images = grab(source, args.frames)
        finally:
            source.close()
    else:
        images = []
        for path in args.images:
            image = cv2.imread(path, cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise ConfigError("images", f"{path} is not an image OpenCV can read")
            images.append(image)
    if not images:
        raise ConfigError("images", "give --images FILE ... or --camera INDEX")
    calibration = calibrate(images, (args.columns, args.rows), args.pitch, origin_mm=tuple(args.origin))
    calibration.save(args.out)
    print(
        f"calibrated from {len(images)} image(s): "
        f"reprojection error {calibration.reprojection_error_px:.3f} px, "
        f"{calibration.px_per_mm():.3f} px/mm at the centre, radial k1 {calibration.distortion[0]:+.4f}"
    )
    print(f"saved to {args.out}")
    return 0


def _bend(args: argparse.Namespace) -> int:
    import json
    from pathlib import Path

    from lcn_core.vision import bending

    source = Path(args.source)
    if source.suffix.lower() == ".csv":
        series = bending.AngleSeries.read_csv(source)
    else:
        if args.base is None:
            raise ConfigError("base", "give the strip's fixed base point: --base X Y (pixels)")
        frames, video_fps = bending.read_frames(source)
        fps = args.fps or video_fps
        if fps is None:
            raise ConfigError("fps", "images carry no frame rate: give --fps")
        series = bending.measure_angles(frames, tuple(args.base), args.axis, fps)
        series.write_csv(args.csv)
        print(f"{len(series.found)} frames, strip found in {int(series.found.sum())}; angles in {args.csv}")
    figures = bending.analyse(series, args.light_on, args.light_off)
    report = {"figures": figures.to_dict()}
    fit = None
    if args.fit:
        fit = bending.fit_model(series, [(figures.light_on_s, figures.light_off_s)], contact=args.contact)
        report["model"] = fit.to_dict()
        if args.predict:
            on, off = args.predict
            times = series.time_s
            predicted = fit.model.angle(times, [(on, off)])
            report["prediction"] = {
                "schedule": [on, off],
                "peak_deg": float(predicted.max() - fit.model.start_deg),
            }
    bending.plot_png(series, args.plot, figures, fit)
    print(json.dumps(report, indent=2))
    print(f"plot in {args.plot}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    import time

    from app.config import Settings
    from app.db import repository
    from app.db.session import open_registry
    from app.jobs.runner import JobRunner
    from app.jobs.sweep import load_spec, plan_sweep, queue_sweep, summarise, table
    from lcn_core.errors import require_int

    spec = load_spec(args.spec)
    plan_sweep(spec)  # every child checked before anything connects or queues
    overrides = {"executor": args.executor, "ray_address": args.ray_address}
    if args.parallel is not None:
        overrides["max_parallel_jobs"] = require_int("--parallel", args.parallel, low=1, high=4096)
    settings = Settings(**{k: v for k, v in overrides.items() if v is not None})
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    _, factory = open_registry(settings)
    sweep_id = queue_sweep(factory, spec, tags=args.tag or ())
    with factory.begin() as session:
        count = len(repository.children_of(session, sweep_id))
    print(f"sweep {sweep_id}: {count} children queued (registry {settings.resolved_database_url()})")
    if args.queue:
        print("a running dashboard starts them; follow with: lcn runs show", sweep_id)
        return 0
    runner = JobRunner(settings, factory, only_parent=sweep_id)
    started, shown, status = time.monotonic(), None, "running"
    try:
        while status == "running":
            runner.tick()
            with factory.begin() as session:
                status = repository.get_run(session, sweep_id).status
                counts = summarise(session, repository.get_run(session, sweep_id))["counts"]
            line = ", ".join(f"{n} {state}" for state, n in counts.items() if n)
            if line != shown:
                print(f"[{time.monotonic() - started:7.1f} s] {line}", flush=True)
                shown = line
            time.sleep(runner.poll_interval)
    except KeyboardInterrupt:
        print("stopping: the sweep and its running children are cancelled", file=sys.stderr)
        runner.cancel(sweep_id)
        while runner.executor.active():
            runner.tick()
            time.sleep(runner.poll_interval)
        runner.tick()
        runner.executor.close()
        return 130
    runner.executor.close()
    with factory.begin() as session:
        sweep = repository.get_run(session, sweep_id)
        print(table(summarise(session, sweep)))
        print(f"sweep {sweep_id} {sweep.status}{': ' + sweep.error if sweep.error else ''}")
        return 0 if sweep.status == "succeeded" else 1


def _runs(args: argparse.Namespace) -> int:
    from app.config import Settings
    from app.db import repository
    from app.db.session import open_registry

    _, factory = open_registry(Settings())
    with factory.begin() as session:
        if args.action == "list":
            runs = repository.list_runs(session, limit=args.limit, status=args.status)
            print(f"{'id':>5} {'kind':<8} {'status':<12} {'created (UTC)':<20} {'episodes':>8}  name")
            for run in runs:
                count = repository.episode_count(session, run.id)
                print(
                    f"{run.id:>5} {run.kind:<8} {run.status:<12} {run.created_at:%Y-%m-%d %H:%M:%S} "
                    f"{count:>8}  {run.name}"
                )
            return 0
        run = repository.get_run(session, args.run_id)
        if run is None:
            raise ConfigError("run_id", f"no run {args.run_id} in the registry")
        print(f"run {run.id}: {run.kind} {run.name!r}, {run.status}")
        print(f"  created {run.created_at}, started {run.started_at}, finished {run.finished_at}")
        print(f"  version {run.package_version}, commit {run.git_commit or 'unknown'}")
        if run.error:
            print(f"  error: {run.error}")
        print(f"  config: {run.config}")
        print(f"  episodes recorded: {repository.episode_count(session, run.id)}")
        for stage in run.stages:
            print(f"  stage {stage.index}: {stage.name}, {stage.episodes} episodes, {stage.env_steps} steps")
        for artifact in run.artifacts:
            print(f"  {artifact.kind} {artifact.role}: {artifact.path} (sha256 {artifact.sha256[:12]}...)")
        for evaluation in repository.evaluations_of(session, run.id):
            print(
                f"  evaluation {evaluation.policy_ref}: "
                f"success@{evaluation.max_steps} {evaluation.success_rate:.2%} "
                f"[{evaluation.ci_low:.2%}, {evaluation.ci_high:.2%}] over {evaluation.episodes:,} episodes"
            )
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lcn", description="lcn-lab: light-driven soft micro-robot control."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    serve = sub.add_parser("serve", help="start the dashboard (FastAPI) on the embedded defaults")
    serve.add_argument("--host", help="interface to listen on (default LCN_HOST or 127.0.0.1)")
    serve.add_argument("--port", type=int, help="TCP port (default LCN_PORT or 8000)")
    serve.set_defaults(run=_serve)

    sim = sub.add_parser("sim", help="run simulated episodes with random actions and print their outcomes")
    sim.add_argument("--stage", type=int, default=1, choices=(1, 2, 3, 4), help="randomness stage (1-4)")
    sim.add_argument("--episodes", type=int, default=1000, help="episodes to run (>= 1)")
    sim.add_argument(
        "--max-steps", type=int, default=20, help="step limit per episode (>= 1; thesis: 20, eval 50)"
    )
    sim.add_argument("--seed", type=int, default=0)
    sim.add_argument("--reward", default="thesis-code", choices=tuple(REWARD_PRESETS))
    sim.add_argument("--forward-noise", default="after", choices=("after", "before"))
    sim.add_argument(
        "--target", type=float, nargs=2, metavar=("X", "Y"), help="fixed target (inside the circle)"
    )
    sim.add_argument("--render", metavar="PNG", help="draw the first episode's trajectory to this PNG file")
    sim.set_defaults(run=_sim)

    train = sub.add_parser("train", help="train a deep-Q controller (a preset, a curriculum or one stage)")
    train.add_argument(
        "--preset", default="fast", choices=("fast", "thesis"), help="hyper-parameters (default fast)"
    )
    train.add_argument(
        "--curriculum", choices=("fast", "thesis"), help="stages to train through (default: the preset's)"
    )
    train.add_argument(
        "--stage", type=int, choices=(1, 2, 3, 4), help="train one stage instead of a curriculum"
    )
    train.add_argument("--episodes", type=int, help="budget in episodes (with --stage)")
    train.add_argument("--steps", type=int, help="budget in env steps (with --stage; default 200000)")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument(
        "--reward",
        choices=tuple(REWARD_PRESETS),
        help="reward for every stage (default: a stage's own; with --stage, the preset's)",
    )
    train.add_argument("--out", help="output folder (default LCN_DATA_DIR/runs/train-TIME)")
    train.add_argument(
        "--resume", metavar="CHECKPOINT", help="continue from a checkpoint.pt (same preset and stages)"
    )
    train.add_argument(
        "--eval-every", type=int, default=10_000, help="env steps between evaluations (best policy)"
    )
    train.add_argument("--eval-episodes", type=int, default=10_000, help="episodes per periodic evaluation")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.add_argument("--no-registry", action="store_true", help="do not record the run in the registry")
    train.set_defaults(run=_train)

    ev = sub.add_parser(
        "eval", help="evaluate a policy file or a baseline (greedy, greedy:DEG, random, oracle)"
    )
    ev.add_argument("policy", help="policy file (.pt) or baseline name")
    ev.add_argument("--stage", type=int, default=4, choices=(1, 2, 3, 4))
    ev.add_argument(
        "--target",
        type=float,
        nargs=2,
        metavar=("X", "Y"),
        help="one fixed target for every episode (default: the stage's schedule)",
    )
    ev.add_argument(
        "--schedule", choices=("fixed", "six", "random"), help="target schedule (default: the stage's)"
    )
    ev.add_argument("--episodes", type=int, default=EVAL_EPISODES)
    ev.add_argument("--max-steps", type=int, nargs="+", default=[20, 50], help="step limits (default 20 50)")
    ev.add_argument("--seed", type=int, default=7)
    ev.add_argument("--forward-noise", default="after", choices=("after", "before"))
    ev.set_defaults(run=_eval)

    orc = sub.add_parser(
        "oracle", help="solve the dynamic-programming oracle: success ceiling and its policy"
    )
    orc.add_argument("--stage", type=int, default=4, choices=(1, 2, 3, 4))
    orc.add_argument("--max-steps", type=int, default=20, help="horizon K (default 20)")
    orc.add_argument("--episodes", type=int, default=100_000, help="episodes for the ceiling and the check")
    orc.add_argument("--seed", type=int, default=7)
    orc.add_argument("--forward-noise", default="after", choices=("after", "before"))
    orc.add_argument("--out", help="write the oracle policy to this file")
    orc.set_defaults(run=_oracle)

    console = sub.add_parser(
        "console", help="fire legs by hand from the terminal (keys 1, 2, 3; space = e-stop)"
    )
    console.add_argument("--url", help="the dashboard (default http://127.0.0.1:LCN_PORT)")
    console.add_argument("--token", help="access token (default LCN_TOKEN or DATA_DIR/token)")
    console.add_argument(
        "--holder", default=f"console@{os.uname().nodename}", help="name shown with the lease"
    )
    console.add_argument("--duration", type=float, default=1.0, help="laser on-time per fire, s (default 1)")
    console.add_argument("--jog", type=float, default=0.5, help="jog step, mm (default 0.5)")
    console.set_defaults(run=_console)

    emulator = sub.add_parser(
        "emulator", help="run a device emulator as a TCP server (kdc101, sc10 shutter, line-protocol laser)"
    )
    emulator.add_argument("device", choices=("kdc101", "sc10", "line"))
    emulator.add_argument("--serial", type=int, default=27000001, help="the serial number it reports")
    emulator.add_argument("--host", default="127.0.0.1")
    emulator.add_argument(
        "--port", type=int, default=4101, help="TCP port; the driver opens socket://HOST:PORT"
    )
    emulator.set_defaults(run=_emulator)

    vision = sub.add_parser("vision", help="camera calibration from the dot grid (images or a live camera)")
    vision.add_argument("action", choices=("calibrate",))
    vision.add_argument("--images", nargs="*", default=[], help="image files of the dot grid")
    vision.add_argument("--camera", help="a camera index or device to grab frames from instead")
    vision.add_argument("--frames", type=int, default=5, help="frames to grab from --camera")
    vision.add_argument("--columns", type=int, default=6, help="dots per row of the grid")
    vision.add_argument("--rows", type=int, default=5, help="rows of dots")
    vision.add_argument("--pitch", type=float, default=9.3053, help="dot spacing, mm")
    vision.add_argument(
        "--origin",
        type=float,
        nargs=2,
        default=(0.0, 0.0),
        metavar=("X", "Y"),
        help="workspace mm of the bottom-left dot",
    )
    vision.add_argument("--out", default="calibration.json", help="where to save the calibration (JSON)")
    vision.set_defaults(run=_vision)

    bend = sub.add_parser(
        "bend",
        help="bending-strip analysis: the angle per frame of a video (or a CSV), its figures, a model fit",
    )
    bend.add_argument("source", help="a video file, a folder of images, or an angle CSV from an earlier run")
    bend.add_argument(
        "--base", type=float, nargs=2, metavar=("X", "Y"), help="the strip's fixed base, pixels"
    )
    bend.add_argument("--axis", type=float, default=90.0, help="the fixed axis, degrees (0 right, 90 up)")
    bend.add_argument("--fps", type=float, help="frame rate (default: the video's own)")
    bend.add_argument("--light-on", type=float, help="light on, s (default: found from the curve)")
    bend.add_argument("--light-off", type=float, help="light off, s (default: found from the curve)")
    bend.add_argument("--fit", action="store_true", help="fit the photothermal strip model")
    bend.add_argument("--contact", action="store_true", help="the model may touch the substrate")
    bend.add_argument(
        "--predict",
        type=float,
        nargs=2,
        metavar=("ON", "OFF"),
        help="with --fit: the bend for this light period",
    )
    bend.add_argument("--csv", default="bending.csv", help="where to write the angles")
    bend.add_argument("--plot", default="bending.png", help="where to draw the curve")
    bend.set_defaults(run=_bend)

    sweep = sub.add_parser(
        "sweep",
        help="run a sweep (a JSON or TOML spec: base, grid, points) and print its ranked children",
    )
    sweep.add_argument("spec", help="the sweep spec file (.json or .toml)")
    sweep.add_argument("--executor", choices=("local", "ray"), help="where the children run (LCN_EXECUTOR)")
    sweep.add_argument("--ray-address", help="the Ray cluster (LCN_RAY_ADDRESS; default a private one)")
    sweep.add_argument("--parallel", type=int, help="children at once (LCN_MAX_PARALLEL_JOBS)")
    sweep.add_argument("--tag", action="append", help="a tag on the sweep and its children (repeatable)")
    sweep.add_argument(
        "--queue", action="store_true", help="only queue the children, for a running dashboard to start"
    )
    sweep.set_defaults(run=_sweep)

    db = sub.add_parser("db", help="the registry database: upgrade (apply migrations), current, downgrade")
    db.add_argument("action", choices=("upgrade", "current", "downgrade"))
    db.set_defaults(run=_db)

    runs = sub.add_parser("runs", help="the run registry: list, show ID")
    runs_sub = runs.add_subparsers(dest="action", required=True, metavar="ACTION")
    runs_list = runs_sub.add_parser("list", help="the latest runs")
    runs_list.add_argument("--limit", type=int, default=50)
    runs_list.add_argument("--status", choices=RUN_STATUSES)
    runs_show = runs_sub.add_parser("show", help="one run in full")
    runs_show.add_argument("run_id", type=int)
    runs.set_defaults(run=_runs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from pydantic import ValidationError

    from app.db.engine import RegistryUnavailable

    try:
        return args.run(args)
    except ConfigError as error:
        parser.exit(2, f"lcn {args.command}: error: {error}\n")
    except ValidationError as error:  # a bad LCN_* setting or config-file value
        problems = "; ".join(
            f"LCN_{'_'.join(str(p) for p in e['loc']).upper()}: {e['msg']}" for e in error.errors()
        )
        parser.exit(2, f"lcn {args.command}: error: {problems}\n")
    except RegistryUnavailable as error:
        parser.exit(1, f"lcn {args.command}: error: {error}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
