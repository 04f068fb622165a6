"""PPO hyperparameters for rl_zoo3 (`--conf-file mrcap_env.zoo.ppo`); see `ppo.yml`."""

from mrcap_env.zoo import load

hyperparams = load("ppo")
