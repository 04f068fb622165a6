"""SAC hyperparameters for rl_zoo3 (`--conf-file mrcap_env.zoo.sac`); see `sac.yml`."""

from mrcap_env.zoo import load

hyperparams = load("sac")
