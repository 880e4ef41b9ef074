"""terrain: self-supervised audio-visual terrain type discovery (Kurobe et al., IEEE Access 2021)."""

__version__ = "0.1.0"

from omegaconf import OmegaConf

# conf/hydra/default.yaml: `resume=<run dir>` runs in that directory, otherwise in a new one.
OmegaConf.register_new_resolver("if_null", lambda value, default: default if value is None else value, replace=True)
