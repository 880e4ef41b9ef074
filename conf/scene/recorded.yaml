# Your own recording in the documented format (docs/DATASET.md):
#   python -m terrain.train scene=recorded scene.name=<directory name> [paths.data_dir=/where/scenes/live]
# or scene.path=/full/path/to/scene to point at it directly.
name: ???
path: null
synthetic: null
