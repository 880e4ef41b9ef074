"""Lightning callbacks: pseudo-label regeneration and TensorBoard logging. Thin: the work is elsewhere."""

from terrain.callbacks.pseudo_labels import PseudoLabelCallback, PseudoLabels, cluster, encode_split
from terrain.callbacks.reconstructions import ReconstructionLogger

__all__ = ["PseudoLabelCallback", "PseudoLabels", "ReconstructionLogger", "cluster", "encode_split"]
