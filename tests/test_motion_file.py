"""A motion model's JSON as typed records (lcn_core/sim/motion_file.py): every file the product
writes reads back as the same model, a bad one is a ConfigError naming the key and its range, and
the job specs publish the records' ranges in their schema."""

from __future__ import annotations

import json

import pytest

from app.jobs.specs import TrainSettings
from lcn_core.errors import ConfigError
from lcn_core.sim.motion import MotionEnsemble, MotionModel, motion_from_dict, normal_model, thesis_model
from lcn_core.sim.motion_file import MotionModelFile
from lcn_core.sim.schedule import Change, MotionSchedule, load_truth

FIT = normal_model(
    {
        "left": {"pre_turn_deg": (-24.0, 3.0), "advance": (0.5, 0.2), "post_turn_deg": (-1.0, 0.5)},
        "middle": {"pre_turn_deg": (0.0, 2.0), "advance": (11.0, 1.5), "post_turn_deg": (0.0, 9.0)},
        "right": {"pre_turn_deg": (25.0, 3.0), "advance": (0.4, 0.2), "post_turn_deg": (1.0, 0.5)},
    },
    name="fit",
)


@pytest.mark.parametrize("stage", [1, 2, 3, 4])
@pytest.mark.parametrize("forward_noise", ["after", "before"])
def test_every_model_the_product_writes_reads_back_the_same(stage, forward_noise):
    model = thesis_model(stage, forward_noise)
    assert MotionModel.from_dict(json.loads(json.dumps(model.to_dict()))) == model


def test_a_fit_with_intervals_an_ensemble_and_a_schedule_read_back(tmp_path):
    fitted = {**FIT.to_dict(), "intervals": {"left": {"advance": {"mean": 0.5, "mean_ci95": [0.4, 0.6]}}}}
    assert MotionModel.from_dict(fitted) == FIT  # a fit's intervals ride along
    ensemble = MotionEnsemble(FIT, (thesis_model(4), FIT))
    assert motion_from_dict(json.loads(json.dumps(ensemble.to_dict()))) == ensemble
    schedule = MotionSchedule(FIT, (Change("middle", "advance", "mean", "fatigue", 0, 4.0, rate=100.0),))
    assert load_truth(schedule.save(tmp_path / "tiring.json")) == schedule


def _with_middle_advance(**advance: object) -> dict:
    data = FIT.to_dict()
    data["legs"]["middle"]["advance"] = advance
    return data


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (
            _with_middle_advance(kind="normal", mean=11.0, sd=-1.0),
            r"^model\.legs\.middle\.advance\.sd: must be in \[0, inf\)",
        ),
        (
            _with_middle_advance(kind="normal", mean=float("nan"), sd=1.0),
            r"^model\.legs\.middle\.advance\.mean: must be in",
        ),
        (
            _with_middle_advance(kind="normal", mean=11.0, sdd=1.0),
            r"^model\.legs\.middle\.advance\.sd: is required",
        ),
        (_with_middle_advance(kind="uniform", to=3.0), r"^model\.legs\.middle\.advance\.from: is required"),
        (
            _with_middle_advance(kind="gauss"),
            r"^model\.legs\.middle\.advance: must have a kind: one of point, uniform",
        ),
        ({"legs": {"left": {}}}, r"^model\.legs\.left\.pre_turn_deg: is required"),
        ({"leg": {}}, r"^model\.legs: is required"),
        ([1, 2], r"^model: must be an object"),
    ],
)
def test_a_bad_model_is_a_config_error_naming_the_key_and_its_range(data, message):
    with pytest.raises(ConfigError, match=message):
        MotionModel.from_dict(data)


def test_the_specs_schema_carries_the_models_ranges_and_the_form_takes_it_as_json():
    schema = TrainSettings.model_json_schema()
    assert schema["properties"]["model"]["x-input"] == "json"
    normal = schema["$defs"]["NormalFile"]["properties"]
    assert normal["sd"]["minimum"] == 0.0 and "minimum" not in normal["mean"]
    assert set(schema["$defs"]["UniformFile"]["properties"]) == {"kind", "from", "to"}
    assert (
        MotionModelFile.model_validate(FIT.to_dict()).model_dump(mode="json")["legs"] == FIT.to_dict()["legs"]
    )
