"""The newcomer's rehearsal on the twin (issue: from a new robot to a fitted controller): each
finding, reproduced through the API as the panel meets it."""

from __future__ import annotations

import json

import pytest

from app.config import Settings
from tests.serving import dashboard
from tests.waiting import eventually

TOKEN = "rehearsal-token-0123456789"


@pytest.fixture
def rig_api(tmp_path):
    with dashboard(tmp_path, TOKEN, run_jobs=False, rig_time_scale=20.0, viser=False) as api:
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        assert api.post("/api/rig/arm").status_code == 200
        yield api


def test_every_baseline_lcn_eval_takes_deploys_and_a_bad_one_gets_one_error(rig_api):
    launch = {"episodes": 1, "max_steps": 2, "fire_duration_s": 0.01, "frame_period_s": 5.0}
    bad = rig_api.post("/api/rig/runs", json={**launch, "baseline": "greedy:200"})
    assert bad.status_code == 422
    fields = bad.json()["fields"]
    assert [f["field"] for f in fields] == ["baseline"], fields  # not also "give exactly one of ..."
    assert "greedy:DEGREES with a threshold in [0, 180]" in fields[0]["message"]
    started = rig_api.post("/api/rig/runs", json={**launch, "baseline": "greedy:30"})
    assert started.status_code == 202, started.text
    run = started.json()
    assert "greedy:30" in run["name"]
    eventually(lambda: rig_api.get(f"/api/runs/{run['id']}").json()["status"] != "running")
    detail = rig_api.get(f"/api/runs/{run['id']}").json()
    assert detail["status"] == "succeeded" and detail["config"]["baseline"] == "greedy:30", detail
    # numbers that read right: a closed loop computes no reward, and its steps are its fires
    [evaluation] = detail["evaluations"]
    assert evaluation["mean_return"] is None
    [summary] = detail["trajectories"]
    replay = rig_api.get(f"/api/runs/{run['id']}/trajectories/0").json()
    assert summary["steps"] == replay["steps"] == len(replay["poses"]) - 1 <= launch["max_steps"]
    page = rig_api.get(f"/api/runs/{run['id']}/report").text  # names the rig, the controller, the robot
    assert "<td>Rig</td><td>simulated</td>" in page and "<td>Controller</td><td>greedy:30</td>" in page
    assert "No oracle ceiling for a closed loop" in page and f"after {summary['steps']} steps" in page
    # progress as a training run's: the episodes counted, each with its fires as its length
    assert detail["episode_count"] == 1 and detail["last_episode"]["length"] == summary["steps"]
    assert detail["last_episode"]["env_steps"] == summary["steps"]

    explore = rig_api.post("/api/rig/runs", json={**launch, "baseline": "explore", "targets": [[45.0, 58.0]]})
    assert explore.status_code == 202, explore.text
    eventually(lambda: rig_api.get(f"/api/runs/{explore.json()['id']}").json()["status"] != "running")
    explored = rig_api.get(f"/api/runs/{explore.json()['id']}").json()
    assert explored["status"] == "succeeded" and explored["evaluations"] == []  # no success to rate
    [listed] = [r for r in rig_api.get("/api/runs?kind=deploy").json()["items"] if r["id"] == explored["id"]]
    assert listed["success_rate"] is None and listed["fires"] == explored["last_episode"]["env_steps"] >= 1


def test_a_deploy_with_random_targets_draws_them_as_training_does(rig_api):
    """Item 7: a twin's closed loop can ask for a target drawn each episode (seeded), starting as
    training does, so its success compares with the simulator's; not together with targets."""
    import numpy as np

    from lcn_core.sim.config import make_config
    from lcn_core.sim.targets import RandomTargets

    launch = {"episodes": 3, "max_steps": 2, "fire_duration_s": 0.01, "frame_period_s": 5.0, "seed": 7}
    both = rig_api.post(
        "/api/rig/runs",
        json={**launch, "baseline": "greedy", "random_targets": True, "targets": [[45.0, 58.0]]},
    )
    assert both.status_code == 422 and [f["field"] for f in both.json()["fields"]] == ["random_targets"]
    started = rig_api.post("/api/rig/runs", json={**launch, "baseline": "greedy", "random_targets": True})
    assert started.status_code == 202, started.text
    run_id = started.json()["id"]
    eventually(lambda: rig_api.get(f"/api/runs/{run_id}").json()["status"] != "running")
    detail = rig_api.get(f"/api/runs/{run_id}").json()
    assert detail["status"] == "succeeded", detail["error"]
    params = make_config(stage=4).params
    drawn = [RandomTargets().sample(np.random.default_rng(7 + e), 1, params)[0].tolist() for e in range(3)]
    seen = [rig_api.get(f"/api/runs/{run_id}/trajectories/{i}").json()["target"] for i in range(3)]
    assert np.allclose(seen, drawn, atol=1e-6) and len({tuple(t) for t in seen}) == 3


def test_the_identify_page_learns_how_wide_each_interval_is_as_fires_come_in(rig_api):
    """Item 6: with the fires so far (here, by hand), each leg's part and its interval's
    half-width, and whether every leg has enough to train on; a run not there is named."""
    empty = rig_api.get("/api/identifications/widths", params={"by_hand": True}).json()
    assert empty["fires"] == 0 and empty["ready"] is False
    for leg in [1, 2, 3] * 2:
        assert rig_api.post("/api/rig/fire", json={"leg": leg, "duration_s": 0.01}).status_code == 200
    now = rig_api.get("/api/identifications/widths", params={"by_hand": True}).json()
    assert (
        now["fires"] == 6
        and [now["legs"][leg]["advance"]["fires"] for leg in ("left", "middle", "right")] == [2] * 3
    )
    assert now["legs"]["middle"]["advance"]["half_width"] is not None and now["ready"] is False
    assert now["enough_per_leg"] == 100
    missing = rig_api.get("/api/identifications/widths", params={"runs": [999]})
    assert missing.status_code == 422 and "no run 999" in missing.text


def test_a_command_that_reads_the_registry_names_it_and_refuses_what_is_not_there(
    tmp_path, monkeypatch, capsys
):
    from app.cli import main
    from app.db import repository
    from app.db.session import open_registry

    monkeypatch.setenv("LCN_DATA_DIR", str(tmp_path / "elsewhere"))
    for command in (["identify", "--runs", "1"], ["runs", "list"], ["report", "1"]):
        with pytest.raises(SystemExit) as refused:
            main(command)
        err = capsys.readouterr().err
        assert refused.value.code == 2 and "no registry at" in err and "LCN_DATA_DIR" in err, command
    assert not (tmp_path / "elsewhere" / "registry.sqlite3").exists()  # no empty one made

    data = tmp_path / "lab"
    monkeypatch.setenv("LCN_DATA_DIR", str(data))
    _, factory = open_registry(Settings(data_dir=data))
    with factory.begin() as session:
        run_id = repository.create_run(session, "deploy", "explore", {"job": "deploy"}, status="succeeded").id
    with pytest.raises(SystemExit) as refused:
        main(["identify", "--runs", str(run_id), "7"])
    err = capsys.readouterr().err
    assert (
        refused.value.code == 2
        and f"registry: sqlite:///{data}" in err
        and "no run 7 in this registry" in err
    )


@pytest.mark.slow
def test_lcn_identify_fits_in_the_running_dashboard_and_names_a_run_it_lacks(tmp_path, monkeypatch, capsys):
    """Item 4: with a dashboard running, ``lcn identify --server`` fits in it, on its registry
    (not a file here, which it never opens), and saves and prints the fit as a local one."""
    from app.cli import main
    from app.console import RigClient
    from lcn_core.sim.motion import MotionModel
    from tests.serving import lcn_serve

    with lcn_serve(tmp_path / "server", token=TOKEN, rig_time_scale="20") as base:
        rest = RigClient(base, TOKEN)
        rest.take_lease("lab")
        rest.call("POST", "/api/rig/arm")
        for leg in [1, 2, 3] * 4:  # twelve fires by hand, in the server's fire log
            rest.call("POST", "/api/rig/fire", {"leg": leg, "duration_s": 0.01})
        monkeypatch.setenv("LCN_TOKEN", TOKEN)
        monkeypatch.setenv("LCN_DATA_DIR", str(tmp_path / "here"))  # no registry here: none is opened
        with pytest.raises(SystemExit) as refused:
            main(["identify", "--runs", "99", "--server", base])
        assert refused.value.code == 2 and "no run 99 in this registry" in capsys.readouterr().err
        out = tmp_path / "robot.json"
        assert main(["identify", "--by-hand", "--server", base, "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert json.loads(printed.out)["fires"] == 12
    assert "identification run" in printed.err and "this robot against the thesis's model" in printed.err
    assert MotionModel.load(out).middle.advance.mean > 0  # a model training can take: the robot swims
    assert not (tmp_path / "here" / "registry.sqlite3").exists()


def test_a_part_the_data_shows_to_be_zero_is_zero_and_lcn_identify_says_how_the_robot_differs(
    tmp_path, monkeypatch, capsys
):
    import csv

    import numpy as np

    from app.cli import main
    from benchmarks.bench_identify import simulated_fires
    from lcn_core.identification.fit import identify
    from lcn_core.sim.motion import thesis_model

    fires = simulated_fires(thesis_model(4), 300, np.random.default_rng(3))
    found = identify(fires)
    still = found.legs["middle"]["pre_turn_deg"]  # the thesis's middle leg does not turn first
    assert (still.mean, still.sd, still.mean_ci95, still.sd_ci95) == (0.0, 0.0, (0.0, 0.0), (0.0, 0.0))
    assert found.model.leg("middle").component("pre_turn_deg").kind == "point"

    path = tmp_path / "fires.csv"
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["leg", "x0", "y0", "a0", "x1", "y1", "a1"])
        writer.writerows([f.leg, f.x0, f.y0, f.a0, f.x1, f.y1, f.a1] for f in fires)
    monkeypatch.chdir(tmp_path)
    assert main(["identify", "--fires", str(path), "--out", "model.json"]) == 0
    out = capsys.readouterr()
    report = json.loads(out.out)
    assert report["legs"]["middle"]["pre_turn_deg"]["mean"] == 0.0
    table = out.err.splitlines()
    assert table[0].startswith("this robot against the thesis's model")
    assert len([line for line in table if line.startswith(("left", "middle", "right"))]) == 9


def test_the_server_reads_a_fires_csv_with_the_one_parser_and_names_a_bad_row(tmp_path):
    with dashboard(tmp_path, TOKEN, run_jobs=False, rig="none", viser=False) as api:
        good = "leg,x0,y0,a0,x1,y1,a1,on_time_s\n1,250,250,0,250,250,-30,0.5\n2,250,250,0,250,268,0,\n"
        read = api.post("/api/identifications/fires-csv", json={"name": "lab.csv", "text": good})
        assert read.status_code == 200, read.text
        assert [f["leg"] for f in read.json()["fires"]] == [1, 2]
        assert read.json()["fires"][0]["on_time_s"] == 0.5 and read.json()["fires"][1]["on_time_s"] is None
        bad = api.post(
            "/api/identifications/fires-csv", json={"name": "lab.csv", "text": good + "3,1,2,x,4,5,6\n"}
        )
        assert bad.status_code == 422
        assert "lab.csv line 4: a0 must be a number; got 'x'" in bad.json()["message"]
        quoted = 'leg,x0,y0,a0,x1,y1,a1\n"1",250,250,0,250,250,-30\n'  # a real CSV reader, not a comma split
        assert api.post("/api/identifications/fires-csv", json={"text": quoted}).status_code == 200


def test_the_densities_the_identify_page_draws_come_from_the_server():
    import numpy as np

    from lcn_core.identification.curves import density_curves
    from lcn_core.sim.motion import Distribution, thesis_model

    x = np.linspace(-50, 50, 20_001)
    for dist in (Distribution.normal(3, 4), Distribution.uniform(-5, 10), Distribution.triangular(2, 6)):
        assert np.trapezoid(dist.density(x), x) == pytest.approx(1.0, abs=1e-3), dist.kind
    assert not Distribution.point(2.0).density(x).any()  # drawn as a line, not a curve
    measured = {"left": {"pre_turn_deg": [-40.0, -20.0, -30.0]}}
    curves = density_curves(measured, thesis_model(4), thesis_model(4))
    left = curves["left"]["pre_turn_deg"]
    assert left["low"] < -40 and left["high"] > -20 and len(left["x"]) == len(left["fitted"]) == 121
    assert left["fitted"] == left["thesis"]
    advance = curves["middle"]["advance"]  # nothing measured: the range holds the models' point value
    point = thesis_model(4).leg("middle").component("advance")
    assert point.kind == "point" and advance["low"] < point.a < advance["high"] and not any(advance["fitted"])


def test_a_running_loop_keeps_its_lease_and_its_end_says_the_rig_is_still_armed(tmp_path):
    settings = {"run_jobs": False, "rig_time_scale": 20.0, "viser": False, "rig_lease_s": 1.0}
    with dashboard(tmp_path, TOKEN, **settings) as api:
        api.headers["X-Rig-Lease"] = api.post("/api/rig/lease", json={"holder": "lab"}).json()["lease_id"]
        assert api.post("/api/rig/arm").status_code == 200
        launch = {"baseline": "greedy", "episodes": 200, "max_steps": 20, "fire_duration_s": 0.05}
        run = api.post("/api/rig/runs", json={**launch, "frame_period_s": 5.0}).json()
        # the loop outlives the lease's lifetime several times over, still holding it
        eventually(
            lambda: (
                api.get(f"/api/runs/{run['id']}").json()["episode_count"] >= 0
                and _trajectories(api, run) >= 3
            )
        )
        state = api.get("/api/rig").json()
        assert state["lease_holder"] == "lab"
        other = api.post("/api/rig/lease", json={"holder": "intruder"}, headers={"X-Rig-Lease": ""})
        assert other.status_code == 409 and "'lab' controls the rig" in other.json()["message"]
        assert api.post(f"/api/runs/{run['id']}/cancel").status_code == 202
        eventually(lambda: api.get(f"/api/runs/{run['id']}").json()["status"] != "running")
        state = api.get("/api/rig").json()
        assert state["armed"] and state["lease_holder"] == "lab"  # a fresh lifetime to decide
        assert any(
            f"closed-loop run {run['id']} ended" in e and "the rig is armed: disarm it" in e
            for e in state["events"]
        )
        assert api.post("/api/rig/disarm").status_code == 200  # the operator decides, on the same lease


def _trajectories(api, run) -> int:
    return len(api.get(f"/api/runs/{run['id']}").json()["trajectories"])
