"""scripts/repoint_records.py: older records (manifest hash only) pointed at a re-recorded
dataset."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from tactile_gym.ffpm.dataset import content_sha256, manifest_sha256, same_dataset
from tactile_gym.ffpm.synthetic import make_synthetic_dataset

SCRIPT = Path(__file__).parents[1] / "scripts" / "repoint_records.py"


def _script():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("repoint_records", SCRIPT)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_repoint_adds_the_content_hash_once(tmp_path: Path) -> None:
    data = tmp_path / "data"
    make_synthetic_dataset(data, n_episodes=3, frames_per_episode=6, resolution=16, seed=1)
    models = tmp_path / "models"
    (models / "sub").mkdir(parents=True)
    old = {
        "dataset": {"path": str(data), "manifest_sha256": "0" * 64},
        "test_metrics": {"mae_n": 0.1},
    }
    other = {"dataset": {"path": str(tmp_path / "elsewhere"), "manifest_sha256": "1" * 64}}
    (models / "sub" / "old.json").write_text(json.dumps(old, indent=2) + "\n")
    (models / "other.json").write_text(json.dumps(other, indent=1) + "\n")
    (models / "not_a_record.json").write_text("[1, 2]\n")
    assert not same_dataset(old["dataset"], data)

    mod = _script()
    assert mod.repoint(models, data, dry_run=True) == [str(models / "sub" / "old.json")]
    assert json.loads((models / "sub" / "old.json").read_text()) == old  # dry run: untouched
    assert mod.repoint(models, data) == [str(models / "sub" / "old.json")]
    text = (models / "sub" / "old.json").read_text()
    new = json.loads(text)["dataset"]
    assert text.startswith('{\n  "dataset"')  # the file's own indent kept
    assert new["content_sha256"] == content_sha256(data) and new[
        "manifest_sha256"
    ] == manifest_sha256(data)
    assert new["manifest_sha256_at_training"] == "0" * 64 and "re-recorded" in new["repointed"]
    assert same_dataset(new, data)
    assert json.loads((models / "other.json").read_text()) == other
    assert mod.repoint(models, data) == []  # once: later runs find the content hash
