# Synthetic stand-in for the paper's Garden scene (classes in terrain/synthetic/library.py: SCENE_CLASSES).
# Written on first use to ${paths.data_dir}/synthetic/Garden_<size>_seed<seed>/ in the recorded-scene format.
name: Garden
synthetic:
  size: ${scene_size}
  seed: 0
  nuisance: hard  # hard | paper (terrain/synthetic/nuisance.py)
