"""Identifying the robot from its fires: the motion model, the thesis's stages as instances of
it, the fire log the rig keeps, a lab's CSV, and the fit's intervals and warnings."""

from __future__ import annotations

import json
import math
import re
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.config import Settings
from app.db import repository
from app.main import create_app
from benchmarks.bench_identify import TRUTHS, simulated_fires
from lcn_core.errors import ConfigError
from lcn_core.identification.fires import Fire, decompose, read_fires_csv
from lcn_core.identification.fit import identify
from lcn_core.sim import dynamics
from lcn_core.sim.config import make_config
from lcn_core.sim.motion import COMPONENTS, LEGS, MotionModel, thesis_model
from tests.serving import dashboard, run_lcn
from tests.waiting import HANG_S

REPO = Path(__file__).resolve().parent.parent
TOKEN = "identify-token-0123456789"


def lcn_on(data: Path, *args: str) -> subprocess.CompletedProcess:
    """``lcn ARGS`` in a process of its own, on a data folder of the test's."""
    return run_lcn(*args, env={"LCN_DATA_DIR": str(data), "PATH": "/usr/bin:/bin"})


def test_the_thesis_stages_are_instances_of_the_motion_model():
    config = make_config(stage=1)
    one = thesis_model(1)
    rng = np.random.default_rng(0)
    for action, leg in enumerate(LEGS):  # stage 1 has no noise: the model and the simulator agree exactly
        hx, hy = dynamics.heading(30.0)
        x, y, a, _, _ = dynamics.advance(200.0, 250.0, 30.0, hx, hy, action, (), config.plan())
        mx, my, ma = one.move(leg, np.array([200.0]), np.array([250.0]), np.array([30.0]), rng)
        assert (float(mx[0]), float(my[0]), float(ma[0])) == pytest.approx((x, y, a))
    four = thesis_model(4)
    assert four.left.pre_turn_deg.to_dict() == {"kind": "uniform", "from": 0.0, "to": -90.0}
    assert four.middle.post_turn_deg.to_dict() == {"kind": "triangular", "centre": 0.0, "half_width": 45.0}
    assert thesis_model(4, "before").middle.pre_turn_deg == four.middle.post_turn_deg
    assert MotionModel.from_dict(json.loads(json.dumps(four.to_dict()))) == four


def test_a_fire_splits_into_turn_advance_turn():
    # heading 90 (facing -x); turn +30 first, advance 10 along 120, then turn -50
    a1 = 120.0
    fire = Fire(2, 0.0, 0.0, 90.0, -10 * math.sin(math.radians(a1)), 10 * math.cos(math.radians(a1)), 70.0)
    parts = decompose([fire])
    assert parts["pre_turn_deg"][0] == pytest.approx(30.0)
    assert parts["advance"][0] == pytest.approx(10.0)
    assert parts["post_turn_deg"][0] == pytest.approx(-50.0)
    still = decompose([Fire(1, 5.0, 5.0, 170.0, 5.0, 5.0, -160.0)])  # no move: the turn is all "before"
    assert still["pre_turn_deg"][0] == pytest.approx(30.0) and math.isnan(still["post_turn_deg"][0])


def test_a_known_robot_is_recovered_from_its_fires_within_the_intervals():
    truth = TRUTHS["drift -25 on forward"]
    found = identify(simulated_fires(truth, 600, np.random.default_rng(3)))
    held = total = 0
    for leg in LEGS:
        for part in COMPONENTS:
            true, fit = truth.leg(leg).component(part), found.legs[leg][part]
            if true.sd == 0 or not fit.determined:
                continue
            for (low, high), value in ((fit.mean_ci95, true.mean), (fit.sd_ci95, true.sd)):
                assert low < high and abs((low + high) / 2 - value) < 2 * (high - low), (leg, part)
                held += low <= value <= high
                total += 1
    assert total == 10 and held >= 9
    assert found.heldout_loglik["model"] > found.heldout_loglik["thesis"] + 5  # the thesis model is far off
    middle = found.model.middle
    assert middle.post_turn_deg.mean == pytest.approx(
        -25.0, abs=1.5
    ) and middle.advance.mean == pytest.approx(18, abs=1)


def test_too_few_fires_are_named_as_not_determined():
    fires = simulated_fires(TRUTHS["weak left leg"], 40, np.random.default_rng(1))
    fires = [f for f in fires if f.leg != 3][:30] + [f for f in fires if f.leg == 3][:4]
    found = identify(fires)
    right = found.legs["right"]
    assert not any(right[part].determined for part in COMPONENTS)
    assert any(w.startswith("right: 4 fire(s)") and "not determined" in w for w in found.warnings)
    assert found.legs["middle"]["advance"].determined


def test_on_time_trends_are_fitted_where_on_times_vary():
    rng = np.random.default_rng(2)
    fires = []
    for _ in range(200):
        on = float(rng.choice([0.5, 1.0, 1.5]))
        turn = 20.0 * on + rng.normal(0, 3)  # a longer pulse turns further
        fires.append(Fire(1, 250.0, 250.0, 0.0, 250.0, 250.0, turn, on_time_s=on))
    slope = identify(fires).legs["left"]["pre_turn_deg"].trends["per_on_time_s"]
    assert slope["slope_ci95"][0] < 20.0 < slope["slope_ci95"][1]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("leg,x0,y0,a0,x1,y1\n1,0,0,0,0,0\n", "line 1: missing column(s) a1"),
        ("leg,x0,y0,a0,x1,y1,a1\n1,0,0,0,0,0,5\n4,0,0,0,0,0,5\n", "line 3: leg must be 1, 2 or 3"),
        ("leg,x0,y0,a0,x1,y1,a1\n2,0,zero,0,0,0,5\n", "line 2: y0 must be a number; got 'zero'"),
        ("leg,x0,y0,a0,x1,y1,a1\n2,0,0,0,0,nan,5\n", "line 2: y1 must be finite"),
        ("leg,x0,y0,a0,x1,y1,a1,on_time_s\n2,0,0,0,0,1,5,-1\n", "line 2: on_time_s must be > 0"),
        ("leg,x0,y0,a0,x1,y1,a1\n", "no fires"),
    ],
)
def test_bad_csv_rows_are_named_with_their_line(tmp_path, text, message):
    path = tmp_path / "fires.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match="fires") as caught:
        read_fires_csv(path)
    assert message in str(caught.value)


def _write_fires(path: Path, fires: list[Fire]) -> Path:
    rows = ["leg,x0,y0,a0,x1,y1,a1"] + [
        ",".join(str(v) for v in (f.leg, f.x0, f.y0, f.a0, f.x1, f.y1, f.a1)) for f in fires
    ]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.slow
def test_lcn_identify_prints_the_fit_as_json_and_saves_the_model(tmp_path):
    csv = _write_fires(
        tmp_path / "fires.csv", simulated_fires(TRUTHS["big noisy turns"], 300, np.random.default_rng(5))
    )
    out = tmp_path / "model.json"
    done = lcn_on(tmp_path / "data", "identify", "--fires", str(csv), "--out", str(out))
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert set(report) >= {"legs", "fires", "heldout_loglik"} and report["fires"] == 300
    assert set(report["legs"]) == set(LEGS)
    for leg in LEGS:
        assert set(report["legs"][leg]) == set(COMPONENTS)
        part = report["legs"][leg]["pre_turn_deg"]
        assert {"mean", "sd", "mean_ci95", "sd_ci95"} <= set(part) and len(part["mean_ci95"]) == 2
    assert set(report["heldout_loglik"]) >= {"model", "thesis"}
    assert MotionModel.load(out).left.pre_turn_deg.mean == pytest.approx(
        report["legs"]["left"]["pre_turn_deg"]["mean"]
    )
    bad = tmp_path / "bad.csv"
    bad.write_text("leg,x0,y0,a0,x1,y1,a1\n7,0,0,0,0,0,0\n")
    refused = lcn_on(tmp_path / "data", "identify", "--fires", str(bad))
    assert refused.returncode == 2 and "line 2: leg must be 1, 2 or 3" in refused.stderr


@pytest.fixture
def armed(tmp_path):
    """A dashboard on the twin (jobs left queued), its rig leased to the test and armed."""
    with dashboard(tmp_path, TOKEN, run_jobs=False) as api:
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        assert api.post("/api/rig/arm").status_code == 200
        yield api


@pytest.mark.slow
def test_every_fire_on_the_rig_goes_to_the_fire_log(armed):
    api = armed
    before = api.get("/api/rig").json()["pose"]
    fired = api.post("/api/rig/fire", json={"leg": 2, "duration_s": 0.05}).json()
    assert fired["fire"]["hit"] == "middle"
    with api.app.state.factory.begin() as session:
        [fire] = repository.fires_of(session, by_hand=True)
    workspace = api.app.state.rig.rig.workspace
    assert (fire.x0, fire.y0) == pytest.approx(workspace.to_sim(*before["middle"]))
    assert (fire.x1, fire.y1) == pytest.approx(workspace.to_sim(*fired["state"]["pose"]["middle"]))
    assert fire.leg == 2 and fire.on_time_s == 0.05
    assert decompose([fire])["advance"][0] == pytest.approx(20.0)  # the thesis's step, in simulator units


# -- the simulator on a motion model ---------------------------------------------------------
def _drift_file(tmp_path: Path) -> Path:
    return TRUTHS["drift -25 on forward"].save(tmp_path / "drift.json")


def test_gymnasium_make_takes_a_motion_model_and_moves_by_it(tmp_path):
    import gymnasium

    import lcn_core.sim  # noqa: F401 (registers LCNSwimmer-v0)
    from lcn_core.sim.motion import Distribution, LegMotion

    fixed = MotionModel(
        left=LegMotion(pre_turn_deg=Distribution.point(-10.0)),
        middle=LegMotion(Distribution.point(5.0), Distribution.point(7.0), Distribution.point(-3.0)),
        right=LegMotion(pre_turn_deg=Distribution.point(10.0)),
        name="fixed",
    )
    env = gymnasium.make(
        "LCNSwimmer-v0", stage=1, model=fixed.save(tmp_path / "fixed.json"), reset_mode="clean"
    )
    env.reset(seed=0)
    x0, y0, a0 = env.unwrapped.pose
    env.step(1)  # turn 5, advance 7 along the new heading, turn -3
    x1, y1, a1 = env.unwrapped.pose
    heading = math.radians(a0 + 5.0)
    assert (x1, y1, a1) == pytest.approx((x0 - 7 * math.sin(heading), y0 + 7 * math.cos(heading), a0 + 2.0))
    env.step(0)
    assert env.unwrapped.pose[2] == pytest.approx(a1 - 10.0)


def test_the_scalar_and_batch_paths_agree_on_an_identified_model():
    from lcn_core.sim import batch

    config = make_config(stage=4, model=TRUTHS["weak left leg"])
    plan = config.plan()
    rng = np.random.default_rng(4)
    n = 200
    x, y, a = rng.uniform(100, 400, n), rng.uniform(100, 400, n), rng.uniform(-180, 180, n)
    actions = rng.integers(0, 3, n)
    u = rng.random((plan.draws_per_step, n))
    expected = []
    for i in range(n):
        h = dynamics.heading(a[i])
        expected.append(dynamics.advance(x[i], y[i], a[i], *h, int(actions[i]), tuple(u[:, i]), plan))
    hx, hy = np.empty(n), np.empty(n)
    batch.headings(a, hx, hy)
    batch.advance_envs(x, y, a, hx, hy, actions, u, batch.plan_arrays(plan))
    got = np.stack([x, y, a, hx, hy], axis=1)
    np.testing.assert_array_equal(got, np.array(expected))  # libm's log1p and cos on both paths
    assert (plan.draws_per_step, plan.middle_offset) == (12, 6)  # left's three normals, then the middle's


@pytest.mark.slow
def test_training_and_evaluation_take_the_model_from_the_cli_and_the_spec(tmp_path):
    from app.jobs.specs import EvaluateSpec, TrainSpec, parse, registry_config

    model = json.loads(_drift_file(tmp_path).read_text())
    resolved = registry_config(TrainSpec(stage=4, steps=1000, model=model))["resolved"]
    drift = resolved["curriculum"]["stages"][0]["motion"]["middle"]["post_turn_deg"]
    assert drift == {"kind": "normal", "a": -25.0, "b": 5.0}  # the run records the robot it trained for
    with pytest.raises(ConfigError, match=r"^model\.legs\.left: is required"):  # refused as it is read
        parse(TrainSpec, {"stage": 4, "steps": 1000, "model": {"legs": {}}})
    registry_config(EvaluateSpec(policy="greedy:30", model=model, episodes=100))
    drift_file = str(tmp_path / "drift.json")
    done = lcn_on(
        tmp_path / "data",
        "eval",
        "greedy:30",
        "--episodes",
        "4000",
        "--max-steps",
        "20",
        "--model",
        drift_file,
    )
    assert done.returncode == 0, done.stderr
    rate = float(re.search(r"greedy:30\s+20\s+[\d,]+\s+([\d.]+)%", done.stdout).group(1))
    assert 58.0 < rate < 70.0  # the drifting robot (the thesis model's greedy: about 97 %)
    top = float(re.search(r"oracle ceiling on this model within 20 steps: ([\d.]+)%", done.stdout).group(1))
    assert rate < top < 85.0  # the oracle's ceiling for this robot, beside the evaluation


@pytest.mark.slow
def test_the_oracle_plans_for_any_model():
    from lcn_core.rl.oracle import Oracle, OracleSpec
    from lcn_core.sim.vector_env import SwimmerVectorEnv

    truth = TRUTHS["drift -25 on forward"]
    starts, _ = SwimmerVectorEnv(num_envs=5000, stage=4, model=truth).reset(seed=7)
    ceiling = Oracle(OracleSpec(stage=4, horizon=20), model=truth).ceiling(starts)
    thesis = Oracle(OracleSpec(stage=4, horizon=20)).ceiling(
        SwimmerVectorEnv(num_envs=5000, stage=4).reset(seed=7)[0]
    )
    assert 0.6 < ceiling < 0.85 and thesis > 0.97  # the drift costs a fifth of the episodes


# -- the identification job ------------------------------------------------------------------
@pytest.mark.slow
def test_an_identification_job_fits_the_fire_log_and_fires_given_and_the_api_shows_it(armed):
    from app.jobs.runner import JobRunner

    api, settings = armed, armed.app.state.settings
    for leg in (2, 2, 1):
        assert api.post("/api/rig/fire", json={"leg": leg, "duration_s": 0.02}).status_code == 200
    given = [vars(f) for f in simulated_fires(TRUTHS["weak left leg"], 120, np.random.default_rng(9))]
    nothing = api.post("/api/identifications", json={})
    assert nothing.status_code == 422 and "nothing to fit" in nothing.json()["message"]
    bad = api.post("/api/identifications", json={"fires": [{**given[0], "leg": 5}]})
    assert bad.status_code == 422 and bad.json()["fields"][0]["field"] == "fires.0.leg"
    launched = api.post("/api/identifications", json={"by_hand": True, "fires": given, "name": "lab robot"})
    assert launched.status_code == 202, launched.text
    run_id = launched.json()["id"]
    runner = JobRunner(
        settings.model_copy(update={"run_jobs": True}), api.app.state.factory, poll_interval=0.2
    )
    assert runner.wait_for(run_id, ("succeeded", "failed"), timeout=HANG_S) == "succeeded"
    body = api.get(f"/api/identifications/{run_id}").json()
    assert body["run"]["kind"] == "identify" and body["request"]["fires_given"] == 120
    assert body["report"]["fires"] == 123  # the three fired by hand, then the 120 given
    assert body["report"]["legs"]["middle"]["advance"]["fires"] > 0
    model = MotionModel.from_dict(body["model"])
    assert model.middle.advance.kind == "normal"
    # the fitted model is what a training launch takes
    checked = api.post("/api/runs/validate", json={"stage": 4, "steps": 1000, "model": body["model"]})
    assert checked.status_code == 200, checked.text
    by_run = api.post("/api/runs/validate", json={"stage": 4, "steps": 1000, "model_run": run_id})
    assert by_run.status_code == 200, by_run.text  # or named by the identification that fitted it
    assert (
        by_run.json()["resolved"]["curriculum"]["stages"][0]["motion"]["name"] == f"identified (run {run_id})"
    )
    robust = {"stage": 4, "steps": 1000, "model_run": run_id, "model_samples": 6}
    robust_check = api.post("/api/runs/validate", json=robust)
    assert robust_check.status_code == 200, robust_check.text  # robots drawn from its intervals
    assert len(robust_check.json()["resolved"]["curriculum"]["stages"][0]["motion"]["variants"]) == 6
    alone = api.post("/api/runs/validate", json={"stage": 4, "model_samples": 6})
    assert alone.status_code == 422 and alone.json()["fields"][0]["field"] == "model_samples"
    both = api.post("/api/runs/validate", json={"stage": 4, "model": body["model"], "model_run": run_id})
    assert both.status_code == 422 and both.json()["fields"][0]["field"] == "model_run"
    assert api.post("/api/evaluations", json={"baseline": "greedy", "model_run": 999}).status_code == 404
    listed = api.get("/api/identifications").json()
    assert [item["id"] for item in listed["items"]] == [run_id]


@pytest.mark.slow
def test_explore_on_a_twin_whose_robot_is_not_the_thesis_then_identify_it(tmp_path):
    """The whole loop without hardware: a hidden robot, the explore controller, the fire log,
    the identification: the drift it finds is the hidden one."""
    from app.jobs.runner import JobRunner

    truth = TRUTHS["drift -25 on forward"].save(tmp_path / "truth.json")
    settings = Settings(
        data_dir=tmp_path, token=TOKEN, run_jobs=False, rig_stage=4, rig_truth=truth, rig_time_scale=20.0
    )
    with TestClient(create_app(settings), base_url="http://127.0.0.1:8000") as api:
        api.headers["Authorization"] = f"Bearer {TOKEN}"
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        api.post("/api/rig/arm")
        explore = {"baseline": "explore", "episodes": 4, "max_steps": 60, "fire_duration_s": 0.005}
        run = api.post("/api/rig/runs", json={**explore, "frame_period_s": 5.0, "targets": [[45.0, 58.0]]})
        assert run.status_code == 202, run.text
        deploy_id = run.json()["id"]
        deadline = time.monotonic() + HANG_S
        while (detail := api.get(f"/api/runs/{deploy_id}").json())["status"] == "running":
            assert time.monotonic() < deadline, "the exploration did not end"
            time.sleep(0.5)
        assert detail["status"] == "succeeded", detail["error"]
        launched = api.post("/api/identifications", json={"runs": [deploy_id]}).json()
        runner = JobRunner(
            settings.model_copy(update={"run_jobs": True}), api.app.state.factory, poll_interval=0.2
        )
        assert runner.wait_for(launched["id"], ("succeeded", "failed"), timeout=HANG_S) == "succeeded"
        report = api.get(f"/api/identifications/{launched['id']}").json()["report"]
    assert report["fires"] >= 150
    drift = report["legs"]["middle"]["post_turn_deg"]
    low, high = drift["mean_ci95"]
    assert low - 2.0 < -25.0 < high + 2.0  # the hidden drift, found (the aim lands where the tracker says)
    advance = report["legs"]["middle"]["advance"]
    assert advance["mean"] == pytest.approx(18.0, abs=1.5)
