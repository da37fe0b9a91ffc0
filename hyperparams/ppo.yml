# PPO on the tactile_gym envs (rl-baselines3-zoo layout: one entry per env id).
# Project keys: env_kwargs (training env arguments; here a larger safety penalty so that
# crashing into the 25 N limit never pays off against riding out a nut), randomization
# (DomainRandomization fields; none given here: the env's defaults, nuts jittered +-10 mm along
# the track and +-2 mm across it, yaw, roughness, F/T noise, plate surface), speed_strata_mm_s
# (n_envs split evenly over these speed ranges, each randomised per episode). The policy sees
# the observation only; checkpoints are ranked on the benchmark suite's validation tracks.
tactile_gym/NutTrack-v0:
  n_envs: 8
  n_timesteps: !!float 6e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=True, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  env_kwargs: "dict(config=dict(task=dict(safety_penalty=200.0)))"
  speed_strata_mm_s: [[10, 40], [40, 80], [80, 120], [120, 150]]

tactile_gym/CircleSlide-v0:
  n_envs: 8
  n_timesteps: !!float 6e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_3e-4
  clip_range: 0.2
  policy_kwargs: "dict(log_std_init=-1.0, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  env_kwargs: "dict(config=dict(task=dict(safety_penalty=200.0)))"
  speed_strata_mm_s: [[10, 40], [40, 80], [80, 120], [120, 150]]
