# rl_zoo3 PPO hyperparameters for the mrcap training ids (mrcap_env.ENV_IDS):
#   python -m rl_zoo3.train --algo ppo --env mrcap/Transport-open-twist-v0 \
#       --gym-packages mrcap_env --conf-file mrcap_env.zoo.ppo
# The values of `mrcap train --algo ppo` (training/learning/hyperparams.py): 8 envs, VecNormalize,
# 256 steps per env and rollout, a 64x64 MLP.
default: &ppo
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0, 'gamma': 0.99}"
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64])"

mrcap/Transport-open-twist-v0:
  <<: *ppo
  n_timesteps: !!float 5e5

mrcap/Transport-open-v0:
  <<: *ppo
  n_timesteps: !!float 1e6

mrcap/Transport-random-twist-v0:
  <<: *ppo
  n_timesteps: !!float 3e6

mrcap/Transport-random-v0:
  <<: *ppo
  n_timesteps: !!float 3e6

# The short ids, for first runs and smoke tests (docs/ecosystem.md).
mrcap/Transport-tiny-v0:
  <<: *ppo
  n_timesteps: !!float 2e5

mrcap/Transport-tiny-twist-v0:
  <<: *ppo
  n_timesteps: !!float 1e5

mrcap/Transport-open-short-v0:
  <<: *ppo
  n_timesteps: !!float 5e5

mrcap/Transport-open-short-twist-v0:
  <<: *ppo
  n_timesteps: !!float 3e5
