"""Scene format, synthetic scenes, per-frame features and the shared DataModule."""

from terrain.datamodules.datamodule import TerrainDataModule, resolve_scene_dir
from terrain.datamodules.features import FeatureConfig, SplitFeatures, load_split_features, mfcc_per_frame
from terrain.datamodules.scene import SceneFormatError, SceneInfo, read_scene_info

__all__ = ["TerrainDataModule", "resolve_scene_dir", "FeatureConfig", "SplitFeatures", "load_split_features",
           "mfcc_per_frame", "SceneFormatError", "SceneInfo", "read_scene_info"]
