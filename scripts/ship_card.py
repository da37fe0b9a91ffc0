"""Ship a trained baseline: copy its card and ONNX actor into the package under a shipped name.

    python scripts/ship_card.py runs/baselines/ppo-residual-image ppo-residual-image

The card keeps its training record; its ``name`` becomes the shipped name and
``training.trained_as`` the run's. A shipped name that exists already is refused (ship under a
new name: the old card's results and the driver mixes that name it stay as they were). The card
is loaded back through the benchmark's card loader before anything is written.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from tactile_gym.benchmarks.entrants import load_card
from tactile_gym.fileio import atomic_path, atomic_write_text
from tactile_gym.shipped import shipped_models_dir


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="the run's output path, without suffix")
    parser.add_argument("name", help="the shipped name")
    args = parser.parse_args()
    src = args.run.with_suffix("")
    load_card(src.with_suffix(".json"))  # refuses a card that does not load, naming why
    dst = shipped_models_dir() / "policies" / args.name
    for suffix in (".json", ".onnx"):
        if dst.with_suffix(suffix).exists():
            parser.error(f"{dst.with_suffix(suffix)} exists: ship under a new name")
    card = json.loads(src.with_suffix(".json").read_text(encoding="utf-8"))
    card["name"] = args.name
    card["training"]["trained_as"] = src.name
    with atomic_path(dst.with_suffix(".onnx")) as tmp:
        shutil.copyfile(src.with_suffix(".onnx"), tmp)
    atomic_write_text(dst.with_suffix(".json"), json.dumps(card, indent=1) + "\n")
    print(f"shipped {args.name} from {src}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
