"""One spec per job kind: the API's launch bodies, the CLI's options and the worker's registry
rows are the same settings with the same defaults (docs/architecture.md, "Job specs")."""

from __future__ import annotations

import argparse
import threading
import time
from concurrent.futures import Future

import pytest

from app.api.schemas.analyses import AnalysisLaunch
from app.api.schemas.evaluations import EvaluationLaunch
from app.api.schemas.rig import DeployLaunch
from app.api.schemas.runs import RunLaunch
from app.api.schemas.sweeps import SweepLaunch
from app.cli import build_parser
from app.cli.options import spec_from_args
from app.jobs.specs import (
    AnalysisSettings,
    AnalysisSpec,
    DeploySettings,
    DeploySpec,
    EvaluateSettings,
    EvaluateSpec,
    SweepSettings,
    TrainSettings,
    TrainSpec,
    from_registry,
    parse_job,
    registry_config,
)
from lcn_core.errors import ConfigError
from lcn_core.rig.errors import RigTimeout
from lcn_core.rig.status import AllOf, RigStatus, Status

LAUNCHES = [
    (RunLaunch, TrainSettings),
    (EvaluationLaunch, EvaluateSettings),
    (AnalysisLaunch, AnalysisSettings),
    (DeployLaunch, DeploySettings),
    (SweepLaunch, SweepSettings),
]


@pytest.mark.parametrize(("launch", "settings"), LAUNCHES)
def test_every_launch_body_is_its_specs_settings_with_the_same_defaults(launch, settings):
    for name, field in settings.model_fields.items():
        assert name in launch.model_fields, name
        body_field = launch.model_fields[name]
        assert body_field.get_default(call_default_factory=True) == field.get_default(
            call_default_factory=True
        ), name
        assert body_field.metadata == field.metadata, name  # the same limits


def _subcommand(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return commands.choices[name]


@pytest.mark.parametrize(
    ("command", "settings", "skipped", "positional"),
    [
        ("train", TrainSettings, set(), []),
        ("eval", EvaluateSettings, {"trajectories"}, ["greedy"]),
        ("bend", AnalysisSettings, set(), ["angles.csv"]),
    ],
)
def test_the_cli_options_are_the_specs_settings(command, settings, skipped, positional):
    parser = _subcommand(build_parser(), command)
    options = {a.dest: a for a in parser._actions if a.option_strings}
    for name, field in settings.model_fields.items():
        if name in skipped:
            continue
        assert f"--{name.replace('_', '-')}" in options[name].option_strings, name
        assert (field.description or "").replace("%", "%%") in (options[name].help or ""), (
            name
        )  # argparse formats help
    # no option given: exactly the spec's (and so the API's) defaults
    assert spec_from_args(settings, parser.parse_args(positional)) == settings()


def test_a_cli_option_reaches_the_spec_and_a_bad_one_names_the_field():
    parser = _subcommand(build_parser(), "train")
    args = parser.parse_args(
        ["--stage", "2", "--steps", "500", "--dqn", '{"lr": 0.01}', "--checkpoint-every", "7"]
    )
    spec = spec_from_args(TrainSpec, args)
    assert (spec.stage, spec.steps, spec.dqn.model_dump(), spec.checkpoint_every) == (2, 500, {"lr": 0.01}, 7)
    with pytest.raises(ConfigError, match=r"^checkpoint_every: must be >= 1; got 0$"):
        spec_from_args(TrainSpec, parser.parse_args(["--checkpoint-every", "0"]))


@pytest.mark.parametrize(
    "spec",
    [
        TrainSpec(stage=1, steps=100, stage_overrides={"0": {"episodes": 3}}, dqn={"lr": 0.01}),
        EvaluateSpec(policy="greedy:40", target=(100.0, 300.0), max_steps=[20]),
        AnalysisSpec(source="uploads/a/strip.csv", fit=False),
        DeploySpec(policy="greedy", baseline="greedy", targets=[(40.0, 30.0)]),
    ],
)
def test_the_registry_row_reads_back_as_the_same_spec(spec):
    config = registry_config(spec)
    assert from_registry(config) == spec
    if isinstance(spec, TrainSpec):
        assert config["resolved"]["curriculum"]["stages"][0]["episodes"] == 3
        assert config["stage_overrides"] == {"0": {"episodes": 3}}  # only what was given


def test_a_job_that_cannot_run_is_refused_before_it_is_recorded():
    with pytest.raises(ConfigError, match=r"^curriculum: give one of stage"):
        registry_config(TrainSpec(stage=1, curriculum="thesis"))
    with pytest.raises(ConfigError, match=r"^policy: no such file"):
        registry_config(EvaluateSpec(policy="missing.pt"))
    with pytest.raises(ConfigError, match=r"^job: must be one of"):
        parse_job({"job": "dance"})


class _Given(Status):
    """A part that is done at once and records the timeout it was waited with."""

    def __init__(self) -> None:
        self.timeouts: list[float | None] = []

    @property
    def done(self) -> bool:
        return True

    def wait(self, timeout: float | None = None) -> None:
        self.timeouts.append(timeout)


class _Sleeping(Status):
    """A part that takes ``seconds`` of its waiter's time (at least that: a sleep never ends early)."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds

    @property
    def done(self) -> bool:
        return False

    def wait(self, timeout: float | None = None) -> None:
        time.sleep(self.seconds)


def _later(value: object, after_s: float) -> RigStatus:
    future: Future = Future()
    threading.Timer(after_s, future.set_result, (value,)).start()
    return RigStatus("move", future)


def test_statuses_compose_with_and_under_one_deadline():
    both = _later("x", 0.05) & _later("y", 0.1)
    assert isinstance(both, AllOf) and not both.done
    assert both.wait(2.0) == ("x", "y") and both.done
    three = both & RigStatus.completed("z", 3)
    assert three.wait(0.1) == ("x", "y", 3) and len(three.parts) == 3  # flattened
    slow = _later("a", 0.3) & _later("b", 0.3)
    with pytest.raises(RigTimeout):
        slow.wait(0.15)
    given = _Given()
    (_Sleeping(0.1) & given).wait(0.15)
    assert given.timeouts[0] <= 0.05 + 1e-9  # the second part gets what the first left: one deadline
