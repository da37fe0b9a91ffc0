"""Learned force controllers: training (SB3), ONNX export, the shipped policies, and the
controller comparison.

- :mod:`tactile_gym.rl.policies`: v2 policy cards (``models/policies/NAME.json`` + ``.onnx``)
  as controllers, run with onnxruntime only (no torch): ``load_controller``, ``list_policies``.
  A policy sees the env's observation only (optionally frame-stacked).
- :mod:`tactile_gym.rl.evaluate`: one scoring path for built-in laws and learned policies
  (metrics on the TRUE normal force) and the ``tactile-gym compare`` pipeline.
- :mod:`tactile_gym.rl.train` (``train-policy``: trains on the observation, ranks checkpoints on
  the benchmark suite's validation tracks, writes a card) and :mod:`tactile_gym.rl.export` need
  the ``[train]`` extra.

Importing this package imports nothing heavy.
"""
