"""Adapters at the edge of animuscle: they import animuscle, animuscle never imports them.

- :mod:`exporters.usd`: a trial's analysis as OpenUSD (UsdSkel skeleton and animation,
  rigidly skinned segment meshes, time-sampled gastrocnemius meshes), and the skeleton
  animations of ``animuscle blend``, one SkelRoot per method.
"""

__all__ = ["usd"]
