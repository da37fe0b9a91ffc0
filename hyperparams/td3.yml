# TD3 on the tactile_gym envs (rl-baselines3-zoo layout). See ppo.yml for the project keys.
tactile_gym/NutTrack-v0:
  n_envs: 4
  n_timesteps: !!float 1e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 1e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  noise_type: 'normal'
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[128, 128])"
  env_kwargs: "dict(config=dict(task=dict(safety_penalty=200.0)))"
  speed_strata_mm_s: [[10, 40], [40, 80], [80, 120], [120, 150]]
