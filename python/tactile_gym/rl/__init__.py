"""Learned force controllers: training (SB3), ONNX export, the shipped policies, and the
controller comparison.

- :mod:`tactile_gym.rl.policies`: the shipped policies (``models/policies/*.onnx``) as
  controllers, run with onnxruntime only (no torch): ``load_controller``, ``list_policies``.
- :mod:`tactile_gym.rl.evaluate`: one scoring path for built-in laws and learned policies
  (metrics on the TRUE normal force) and the ``tactile-gym compare`` pipeline.
- :mod:`tactile_gym.rl.train` and :mod:`tactile_gym.rl.export` need the ``[train]`` extra.

Importing this package imports nothing heavy.
"""
