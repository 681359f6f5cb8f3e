"""V2F: vision-informed grasp force prediction for damage-aware robotic handling of date fruits."""

__version__ = "0.1.0"
