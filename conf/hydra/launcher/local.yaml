# Parallel local sweeps through joblib: python -m terrain.train -m hydra/launcher=local ...
# Each job runs torch with its own threads: keep n_jobs x threads <= cores, e.g. hydra/launcher=local threads=1.
defaults:
  - joblib

n_jobs: 2
backend: loky
