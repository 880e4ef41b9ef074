"""Plain nn.Modules; the LightningModules in terrain.models compose them."""

from terrain.models.components.augment import augment_ground, random_quarter_turns
from terrain.models.components.conv import ConvDecoder, ConvEncoder
from terrain.models.components.mlp import MLPDecoder, MLPEncoder
from terrain.models.components.resnet import build_resnet
from terrain.models.components.texture import IMAGE_STATS_KEY, image_statistics
from terrain.models.components.vae import GaussianVAE

__all__ = ["augment_ground", "random_quarter_turns", "ConvDecoder", "ConvEncoder", "IMAGE_STATS_KEY", "MLPDecoder", "MLPEncoder", "build_resnet", "GaussianVAE",
           "image_statistics"]
