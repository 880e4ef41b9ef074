# Parallel local sweeps through joblib: python -m terrain.train -m hydra/launcher=local ...
# Each job runs torch with its own threads: on a small machine keep n_jobs * threads <= cores.
defaults:
  - joblib

n_jobs: 2
backend: loky
