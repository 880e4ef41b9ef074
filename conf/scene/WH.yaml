# Synthetic stand-in for the paper's WH scene (classes in terrain/datamodules/synthetic.py: SCENE_CLASSES).
# Written on first use to ${paths.data_dir}/synthetic/WH_<size>_seed<seed>/ in the recorded-scene format.
name: WH
synthetic:
  size: default  # tiny | default (CPU main job) | paper (about 8,000 frames per split, for GPUs)
  seed: 0
