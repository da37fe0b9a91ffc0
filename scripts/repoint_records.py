"""Point older training records at a re-recorded dataset, once, by content hash.

Records written before ``content_sha256`` existed name their dataset by the manifest's byte hash,
which changes whenever the dataset is re-recorded (the manifest holds its creation time), so
``report ffpm`` cannot match them to a dataset re-made by the same deterministic command. This
adds the re-recorded dataset's ``content_sha256`` (creation time left out) to every record under
``--models`` that names ``--data`` by path and has none yet, keeps the old byte hash as
``manifest_sha256_at_training`` and says so in a ``repointed`` note. Later re-recordings then
match by content. The check that the data really are the same stays with ``report ffpm``: it
re-scores every model on the test split and warns where the MAE differs from the record's own
``test_metrics`` by more than 1e-4 N.

    .venv/bin/python scripts/repoint_records.py --data data/ffpm_sim32 [--models models] [--dry-run]
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import sys
from pathlib import Path
from typing import Any

from tactile_gym.ffpm.dataset import content_sha256, manifest_sha256


def _entries(record: dict[str, Any]) -> list[dict[str, Any]]:
    ds = record.get("dataset")
    if not isinstance(ds, dict):
        return []
    return [ds, *[e for e in ds.get("extra_train", []) if isinstance(e, dict)]]


def _indent(text: str) -> int:
    """The file's own indent width (records were written with 1 or 2), so the diff stays small."""
    second = text.split("\n", 2)[1] if text.count("\n") > 1 else ""
    return max(1, len(second) - len(second.lstrip(" ")))


def repoint(models: Path, data: Path, *, dry_run: bool = False) -> list[str]:
    """Returns one line per record changed (or that would be, with ``dry_run``)."""
    content, manifest = content_sha256(data), manifest_sha256(data)
    today = _dt.date.today().isoformat()
    done = []
    for path in sorted(models.rglob("*.json")):
        try:
            text = path.read_text()
            record = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError):
            continue
        if not isinstance(record, dict):
            continue
        changed = False
        for e in _entries(record):
            if Path(str(e.get("path", ""))) != data:
                continue
            if e.get("content_sha256"):
                if e["content_sha256"] != content:
                    print(
                        f"warning: {path}: names {data} with another content hash; left alone",
                        file=sys.stderr,
                    )
                continue
            e.setdefault("manifest_sha256_at_training", e.get("manifest_sha256"))
            e["manifest_sha256"], e["content_sha256"] = manifest, content
            earlier = f" Earlier: {e['repointed']}" if e.get("repointed") else ""
            e["repointed"] = (
                f"{today}: {data} was re-recorded by the same command (scripts/ffpm_runs.sh "
                "datasets); the recorder is "
                "deterministic and only the manifest's created_utc differs, so the manifest sha256 "
                "changed. content_sha256 "
                "(the manifest without its creation time) added by scripts/repoint_records.py. "
                "Check: tactile-gym report "
                "ffpm re-scores this model on the test split and warns if its MAE differs from "
                "this record's test_metrics "
                "by more than 1e-4 N." + earlier
            )
            changed = True
        if changed:
            done.append(str(path))
            if not dry_run:
                path.write_text(json.dumps(record, indent=_indent(text)) + "\n")
    return done


def main() -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument(
        "--data",
        type=Path,
        required=True,
        help="the re-recorded dataset folder, as the records name it",
    )
    p.add_argument("--models", type=Path, default=Path("models"))
    p.add_argument("--dry-run", action="store_true")
    args = p.parse_args()
    for line in repoint(args.models, args.data, dry_run=args.dry_run):
        print(("would repoint " if args.dry_run else "repointed ") + line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
