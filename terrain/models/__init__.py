"""LightningModules. Plain nn.Modules live in terrain.models.components, losses in terrain.models.losses."""

from terrain.models.classifier import TerrainClassifier
from terrain.models.vae import AudioVAE, AudioVisualVAE, VAEModule, VisualVAE

__all__ = ["TerrainClassifier", "AudioVAE", "AudioVisualVAE", "VAEModule", "VisualVAE"]
