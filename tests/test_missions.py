"""Missions (issue #29, its first part): the JSON, and every mistake in it named."""

from __future__ import annotations

import numpy as np
import pytest

from lcn_core.errors import ConfigError
from lcn_core.missions.mission import Mission
from lcn_core.missions.shapes import CircleZone, PolygonZone, inside_zone

TOUR = {
    "name": "a tour and a gate",
    "waypoints": [{"x": 150, "y": 250}, {"x": 350, "y": 250, "tolerance": 20}, [250, 400]],
    "zones": [{"circle": [250, 300, 30]}, {"polygon": [[230, 150], [270, 150], [270, 200], [230, 200]]}],
    "wall_margin": 10,
    "steps_per_waypoint": 40,
    "steps_total": None,
    "start": [150, 200],
}


def test_a_mission_reads_from_json_and_writes_back_the_same(tmp_path):
    mission = Mission.from_dict(TOUR)
    assert [(w.x, w.y, w.tolerance) for w in mission.waypoints] == [
        (150, 250, 30),
        (350, 250, 20),
        (250, 400, 30),
    ]
    assert mission.zones[0] == CircleZone(250, 300, 30) and isinstance(mission.zones[1], PolygonZone)
    assert Mission.load(mission.save(tmp_path / "tour.json")) == mission
    assert mission.free(np.array([250.0, 250.0, 490.0]), np.array([300.0, 175.0, 250.0])).tolist() == [
        False,  # in the circle
        False,  # in the square
        False,  # beyond the wall less its margin
    ]
    assert inside_zone(mission.zones[1], 225.0, 175.0, clearance=6.0)  # near the square: inside by clearance


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"waypoints": []}, "waypoints", "at least one waypoint"),
        (
            {"waypoints": [{"x": 250, "y": 310}]},
            "waypoints[0]",
            "inside keep-out zone 0, the circle at (250, 300)",
        ),
        ({"waypoints": [{"x": 495, "y": 250}]}, "waypoints[0]", "outside the dish: 245.0 from its centre"),
        ({"waypoints": [{"x": 250, "y": "north"}]}, "waypoints[0].y", "finite number"),
        ({"waypoints": [{"x": 0.0, "y": 1.34e154}]}, "waypoints[0]", "outside the dish"),  # no overflow
        (
            {"waypoints": [{"x": 1, "y": 2, "robot": "second"}]},
            "waypoints[0].robot",
            "one robot a mission today",
        ),
        ({"zones": [{"square": [1, 2]}]}, "zones[0]", '{"circle": [x, y, radius]}'),
        ({"zones": [{"polygon": [[0, 0], [1, 1]]}]}, "zones[0].polygon", "at least 3 points"),
        ({"zones": [{"circle": [250, 300, -5]}]}, "zones[0].circle[2]", "must be in"),
        ({"steps_per_waypoint": None, "steps_total": None}, "steps_total", "needs a step budget"),
        ({"wall_margin": 500}, "wall_margin", "must be in"),
        ({"speed": 3}, "speed", "is not a mission setting"),
        ({"start": [250, 175]}, "start", "inside keep-out zone 1, the polygon"),
    ],
)
def test_a_mistake_in_a_mission_is_named(change, field, words):
    with pytest.raises(ConfigError) as caught:
        Mission.from_dict({**TOUR, **change})
    assert caught.value.field == field and words in str(caught.value)


def test_zones_that_close_the_only_way_are_refused_saying_between_which_waypoints():
    """A moat of keep-out around the second waypoint: nothing reaches it. A gap narrower than
    the robot's body is as closed as none; one wide enough is open."""
    walled = {**TOUR, "zones": [], "waypoints": [{"x": 150, "y": 250}, {"x": 350, "y": 250}], "start": None}
    moat = [
        {"circle": [350 + 60 * np.cos(t), 250 + 60 * np.sin(t), 16]}
        for t in np.linspace(0, 2 * np.pi, 13)[:-1]
    ]
    with pytest.raises(ConfigError, match="leave no way from waypoint 0 to waypoint 1") as caught:
        Mission.from_dict({**walled, "zones": moat})
    assert caught.value.field == "zones"
    Mission.from_dict({**walled, "zones": moat[:-2]})  # a moat with a way in

    def gate(gap: float) -> dict:  # two zones across the dish with a gap at y = 250
        return {
            **walled,
            "zones": [
                {"polygon": [[240, 0], [260, 0], [260, 250 - gap / 2], [240, 250 - gap / 2]]},
                {"polygon": [[240, 250 + gap / 2], [260, 250 + gap / 2], [260, 500], [240, 500]]},
            ],
        }

    with pytest.raises(ConfigError, match="for the robot's body"):
        Mission.from_dict(gate(10.0))  # narrower than the body
    assert len(Mission.from_dict(gate(60.0)).zones) == 2


def test_lcn_mission_check_says_what_a_mission_asks_or_exits_2_naming_the_mistake(tmp_path, capsys):
    from app.cli import main

    good = Mission.from_dict(TOUR).save(tmp_path / "tour.json")
    assert main(["mission", "check", str(good)]) == 0
    assert "a tour and a gate: 3 waypoints, 2 keep-out zones" in capsys.readouterr().out
    bad = tmp_path / "bad.json"
    bad.write_text('{"waypoints": [{"x": 250, "y": 310}], "zones": [{"circle": [250, 300, 30]}]}')
    with pytest.raises(SystemExit) as exited:
        main(["mission", "check", str(bad)])
    assert exited.value.code == 2
    assert "waypoints[0]: (250, 310) is inside keep-out zone 0" in capsys.readouterr().err


def test_the_api_checks_a_mission_and_answers_422_naming_the_field(tmp_path):
    from tests.serving import dashboard

    with dashboard(tmp_path, "missions-token-0123456789", run_jobs=False, viser=False) as api:
        read = api.post("/api/missions/validate", json=TOUR)
        bad = api.post("/api/missions/validate", json={**TOUR, "waypoints": [{"x": 495, "y": 250}]})
    assert read.status_code == 200 and read.json()["mission"]["waypoints"][2]["tolerance"] == 30.0
    assert "3 waypoints" in read.json()["summary"]
    assert bad.status_code == 422 and "waypoints[0]" in bad.text and "outside the dish" in bad.text
