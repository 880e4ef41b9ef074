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

# `--help`: predict's own keys only (Hydra would list every group of conf/, which belong to terrain.train).
hydra:
  help:
    app_name: terrain.predict
    template: |-
      terrain.predict: label every frame of a video, a frames folder or a scene split directory with a
      classifier trained by terrain.train (camera only). Writes frame,time_s,label,cluster,confidence as CSV
      (time_s = frame / fps: scene.yaml's inside a scene, else the video's; empty for a bare frames folder).

      python -m terrain.predict ckpt_path=<run>/checkpoints/classifier.ckpt input=<video | frames/ | split dir> [key=value ...]

      Keys (defaults):
      $CONFIG
