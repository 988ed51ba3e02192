"""cmsweep: batched simulation of embodied coupled chaotic systems (MuJoCo/MJX + logistic maps)."""

__version__ = "0.1.0"
