# Synthetic stand-in for the paper's Playground scene (classes in terrain/datamodules/synthetic.py: SCENE_CLASSES).
# Written on first use to ${paths.data_dir}/synthetic/Playground_<size>_seed<seed>/ in the recorded-scene format.
name: Playground
synthetic:
  size: default  # tiny | default (CPU main job) | paper (about 8,000 frames per split, for GPUs)
  seed: 0
