# @package _global_
# Seconds-long smoke run: a tiny synthetic scene, one epoch per stage, the light backbone.
defaults:
  - override /model/classifier: resnet18

scene_size: tiny
stages:
  representation:
    max_epochs: 1
  classifier:
    max_epochs: 1
data:
  frame_stride:
    representation: 4
    classifier: 8
  batch_size: 16
  eval_batch_size: 64
callbacks:
  pseudo_labels:
    every_n_epochs: 0
    max_embedding_points: 64
trainer:
  enable_progress_bar: false
  log_every_n_steps: 1
