"""What the envs observe: the centralised layout and the per-robot view."""

from mrcap_env.observation.layout import ObservationLayout

__all__ = ["ObservationLayout"]
