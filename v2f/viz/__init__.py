"""Recordings for the rerun viewer (rerun-sdk is imported only here, and only when a recording is written)."""
