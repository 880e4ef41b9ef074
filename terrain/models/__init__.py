"""LightningModules. Plain nn.Modules live in terrain.models.components, losses in terrain.models.losses."""

from terrain.models.classifier import TerrainClassifier
from terrain.models.vade import VaDE
from terrain.models.vae import AudioVAE, AudioVisualVAE, VAEModule, VisualVAE

__all__ = ["TerrainClassifier", "AudioVAE", "AudioVisualVAE", "VaDE", "VAEModule", "VisualVAE"]
