# python -m terrain.predict ckpt_path=outputs/train/runs/<run>/checkpoints/classifier.ckpt input=<video|frames/|split dir>
defaults:
  - _self_
  - paths: default
  - hydra: default

task_name: predict
ckpt_path: ???
input: ???
output: ${paths.output_dir}/predictions.csv
batch_size: 64
accelerator: cpu   # cpu | gpu | auto (Lightning)
threads: null
