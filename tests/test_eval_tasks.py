"""star-eval's task: by default the tasks of the dataset the checkpoint was trained on (recorded
by star-train in the checkpoint); without that record, or for an unknown task, a one-line
argument error that lists the known tasks; never a silent default."""
from __future__ import annotations

import dataclasses
import json

import h5py
import pytest

from policy_fixtures import synthetic_dataset, tiny_checkpoint
from star_policy.evaluation import cli as eval_cli
from star_policy.training.checkpoints import STATE_JSON
from star_policy.training.config import load_train_config
from star_policy.training.trainer import Trainer
from star_teleop.dataset.export import write_dataset_index
from star_teleop.dataset.reader import episode_paths
from star_teleop.dataset.settings import ExportSettings

TASK = "postcard_retrieval"


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A checkpoint star-train's Trainer wrote after 1 step on a dataset of TASK episodes."""
    root = tmp_path_factory.mktemp("eval_tasks")
    dataset = synthetic_dataset(root, episodes=1, seconds=1.5)
    for path in episode_paths(dataset):          # synthetic traffic says task "flip"
        with h5py.File(path, "r+") as h5:
            h5.attrs["task"] = TASK
    write_dataset_index(dataset, ExportSettings.from_file())
    base = load_train_config("tiny")
    recipe = dataclasses.replace(base, data=dataclasses.replace(base.data, batch_size=2),
                                 run=dataclasses.replace(base.run, steps=1, save_every=100))
    result = Trainer(recipe, dataset, root / "run", log=lambda _: None).run()
    return result.checkpoint, dataset


def test_the_checkpoint_records_its_datasets_tasks(trained):
    checkpoint, dataset = trained
    assert json.loads((checkpoint / STATE_JSON).read_text())["tasks"] == [TASK]
    assert eval_cli.trained_tasks(checkpoint) == [TASK]
    assert eval_cli.default_tasks(str(checkpoint), external=False) == [TASK]


def test_an_older_checkpoint_names_only_its_dataset(trained, tmp_path):
    checkpoint, dataset = trained
    older = tmp_path / "older"
    older.mkdir()
    state = json.loads((checkpoint / STATE_JSON).read_text())
    del state["tasks"]
    (older / STATE_JSON).write_text(json.dumps(state))
    assert eval_cli.trained_tasks(older) == [TASK]      # read from the dataset it names


def _argument_error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as exit_info:
        eval_cli.main(argv)
    assert exit_info.value.code == 2
    return capsys.readouterr().err.strip().splitlines()[-1]


def test_without_a_record_the_task_must_be_given(tmp_path, capsys):
    checkpoint = tiny_checkpoint(tmp_path / "ckpt")     # a bare model checkpoint
    line = _argument_error(capsys, ["--checkpoint", str(checkpoint)])
    assert "--task is required" in line and str(checkpoint) in line
    line = _argument_error(capsys, ["--external"])
    assert "--task is required with --external" in line


def test_an_unknown_task_is_one_line_listing_the_tasks(trained, capsys):
    line = _argument_error(capsys, ["--checkpoint", str(trained[0]), "--task", "no_such_task"])
    assert line.startswith("star-eval: error: unknown task(s) ['no_such_task']")
    assert all(t in line for t in ("earbud_flipping", "multi_object_grasping", TASK,
                                   "stacked_book_retrieval"))


def test_eval_without_task_runs_the_checkpoints_task(trained, tmp_path, capsys):
    out = tmp_path / "eval.json"
    assert eval_cli.main(["--checkpoint", str(trained[0]), "--episodes", "1", "--seconds", "0.5",
                          "--render-size", "64", "--report", str(out)]) == 0
    assert f"[eval] task(s) {TASK}: the checkpoint's training dataset" in capsys.readouterr().out
    report = json.loads(out.read_text())
    assert report["tasks"] == [TASK] and list(report["per_task"]) == [TASK]
