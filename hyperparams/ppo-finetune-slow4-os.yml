# Fine-tuning the shipped ppo-residual (--init-from) so that it also beats PID-VA at 2 % (20 mm/s):
# the ppo.yml entry with a smaller learning rate (the checkpoint is already good at 5-15 %) and
# half of the envs at slow speed (one stratum around the 2 % benchmark speed, one at 10-40 mm/s),
# the other half at 40-100 and 100-150 mm/s so that the fast speeds are not forgotten;
# overshoot_penalty: a squared overshoot term in the reward (force spikes at the nuts dominate the RMSE).
tactile_gym/NutTrack-v0:
  n_envs: 8
  n_timesteps: !!float 4e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: lin_1e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=True, net_arch=dict(pi=[64, 64], vf=[64, 64]))"
  env_kwargs: "dict(config=dict(task=dict(safety_penalty=200.0)))"
  randomization: "dict(nut_jitter_m=(0.002, 0.002))"
  overshoot_penalty: 0.5
  speed_strata_mm_s: [[15, 25], [10, 40], [40, 100], [100, 150]]
