"""terrain: self-supervised audio-visual terrain type discovery (Kurobe et al., IEEE Access 2021)."""

__version__ = "0.1.0"
