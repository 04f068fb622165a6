# rl_zoo3 SAC hyperparameters for the mrcap training ids (mrcap_env.ENV_IDS):
#   python -m rl_zoo3.train --algo sac --env mrcap/Transport-open-twist-v0 \
#       --gym-packages mrcap_env --conf-file mrcap_env.zoo.sac
# The values of `mrcap train --algo sac` (training/learning/hyperparams.py): one env,
# observations normalised, one gradient step per env step, a 256x256 MLP.
default: &sac
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: MlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': False, 'clip_obs': 10.0, 'gamma': 0.99}"
  learning_rate: !!float 3e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.99
  tau: 0.005
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[256, 256])"

mrcap/Transport-open-twist-v0:
  <<: *sac

mrcap/Transport-open-v0:
  <<: *sac

mrcap/Transport-random-twist-v0:
  <<: *sac
  n_timesteps: !!float 1e6

mrcap/Transport-random-v0:
  <<: *sac
  n_timesteps: !!float 1e6

# The short ids, for first runs and smoke tests (docs/ecosystem.md).
mrcap/Transport-tiny-v0:
  <<: *sac

mrcap/Transport-tiny-twist-v0:
  <<: *sac

mrcap/Transport-open-short-v0:
  <<: *sac

mrcap/Transport-open-short-twist-v0:
  <<: *sac
