"""Training runs leave their curves as TensorBoard event files, live and by ``lcn export``.

The files are read back with TensorBoard's own record format (length, CRC, Event protobuf) and
tensorboardX's protobufs: what TensorBoard itself would read.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from pathlib import Path

import pytest
from tensorboardX.proto import event_pb2

from lcn_core.rl.tensorboard import EPISODE_SCALARS, EPISODES_PER_POINT
from tests.serving import run_lcn

REPO = Path(__file__).resolve().parent.parent


def read_scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    """Every scalar in the folder's event files: tag -> [(step, value)], in file order."""
    scalars: dict[str, list[tuple[int, float]]] = defaultdict(list)
    files = sorted(folder.glob("events.out.tfevents.*"))
    assert files, f"no event files in {folder}"
    for path in files:
        data = path.read_bytes()
        offset = 0
        while offset < len(data):
            (length,) = struct.unpack_from("<Q", data, offset)
            record = data[offset + 12 : offset + 12 + length]  # after the length and its CRC
            offset += 12 + length + 4  # and the record's CRC
            event = event_pb2.Event.FromString(record)
            for value in event.summary.value:
                scalars[value.tag].append((event.step, value.simple_value))
    return dict(scalars)


@pytest.mark.slow
def test_a_training_run_writes_its_curves_and_the_export_writes_the_same(tmp_path):
    env = {"LCN_DATA_DIR": str(tmp_path / "data"), "PATH": "/usr/bin:/bin"}
    episodes = 45
    budget = [
        "--episodes",
        str(episodes),
        "--eval-every",
        "300",
        "--eval-episodes",
        "50",
        "--final-eval-episodes",
        "500",
    ]
    train = run_lcn("train", "--preset", "thesis", "--stage", "1", *budget, "--quiet", env=env)
    assert train.returncode == 0, train.stderr
    live = read_scalars(tmp_path / "data" / "runs" / "run-1" / "tensorboard")
    points = -(-episodes // EPISODES_PER_POINT)  # the last, partial bucket too
    for tag in EPISODE_SCALARS:
        assert len(live[tag]) == points, tag
    steps = [step for step, _ in live["episode/return"]]
    assert steps == sorted(steps) and steps[-1] > 0
    assert all(0.0 <= value <= 1.0 for _, value in live["episode/success_rate"])
    assert live["episode/loss"], "the loss curve is written once learning starts"
    assert len(live["evaluation/success_rate"]) >= 2  # periodic ones, and the stage's last

    export = run_lcn("export", "1", "--tensorboard", tmp_path / "exported", env=env)
    assert export.returncode == 0, export.stderr
    assert (
        "registry: sqlite:///" in export.stderr and f"{episodes} episodes as {points} points" in export.stdout
    )
    exported = read_scalars(tmp_path / "exported")
    assert set(exported) == set(live)
    for tag, series in live.items():
        assert [s for s, _ in exported[tag]] == [s for s, _ in series], tag
        assert [v for _, v in exported[tag]] == pytest.approx([v for _, v in series], rel=1e-5), tag


def test_export_refuses_a_run_that_is_not_there(tmp_path):
    env = {"LCN_DATA_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"}
    done = run_lcn("export", "7", "--tensorboard", tmp_path / "out", env=env)
    assert done.returncode == 2 and "registry: no registry at" in done.stderr  # none made either
    assert not (tmp_path / "registry.sqlite3").exists()
    assert not (tmp_path / "out").exists()
