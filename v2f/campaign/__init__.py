"""Rollout campaigns: a grid of episodes with domain randomisation, on a process pool or a Ray cluster, resumable."""
