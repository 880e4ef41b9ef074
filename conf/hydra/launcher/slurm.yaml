# SLURM through submitit: python -m terrain.train -m hydra/launcher=slurm experiment=ours,audio_em scene=GHC,SH
# seed=0,1,2 trainer=gpu hydra.launcher.partition=<yours>. Extends the plugin's submitit_slurm config.
defaults:
  - submitit_slurm

timeout_min: 120
nodes: 1
tasks_per_node: 1
gpus_per_node: 1
cpus_per_task: 8
mem_gb: 32
partition: null
array_parallelism: 64
