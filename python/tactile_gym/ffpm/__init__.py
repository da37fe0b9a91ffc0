"""FFPM: the Frame-stack Force Prediction Method (paper Sec. III-A to III-D) and its data.

This package imports nothing heavy: the environment runs without torch, so only the training
modules import it, and only when they are imported themselves.

Modules, by what they need:

- ``dataset``    numpy (+ Pillow for ``import_recording``): the on-disk dataset format, splits,
                 T-frame windows, and the importer for real TacTip recordings.
- ``metrics``    numpy: MAE, MSE, MAPE, R², per axis and per speed.
- ``evaluate``   numpy + onnxruntime: scores an exported ONNX model on a dataset split.
- ``synthetic``  numpy: a tiny dataset whose frames encode a known force (tests, smoke runs).
- ``record``     numpy + the Rust extension: records simulated datasets (``tactile-gym dataset``).
- ``report``     numpy + onnxruntime + matplotlib: ``docs/results/ffpm.md``
                 (``tactile-gym report ffpm``).
- ``model``      torch (training only): FFPM, its streaming encoder/head, and the baselines.
- ``losses``     torch (training only): Eq. 9–12.
- ``export``     torch + onnx + onnxruntime (training only): ONNX export with parity checks.
- ``train``      torch (imported lazily inside ``train_ffpm``): the training loop and its CLI.

- ``model_files`` stdlib: the files of one export as a set, their sha256 checked before loading.

CLI mounting (the ``tactile-gym`` entry point lives elsewhere): each of ``train``, ``evaluate``,
``record`` and ``report`` has ``add_parser(subparsers)``, which adds one sub-command
(``train-ffpm``, ``eval-ffpm``, ``dataset``, ``report``) whose ``func`` default is the
``run(args) -> int`` that handles it; building the parsers imports no torch.
``record.add_parser`` registers the whole ``dataset`` command, ``import-recording`` (from
``dataset.add_parser``) included.
"""

__all__ = [
    "dataset",
    "evaluate",
    "export",
    "losses",
    "metrics",
    "model",
    "model_files",
    "record",
    "report",
    "synthetic",
    "train",
]
