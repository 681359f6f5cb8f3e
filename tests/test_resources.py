"""Outputs on another file system: an --out that is a mount point (a tmpfs here, a Docker volume for a user) is
written like any other, because the staging directory lies on the file system of the output, so that its files
are renamed into place, never moved across devices."""

from __future__ import annotations

import shutil
import subprocess
import sys

import pytest

ON_A_MOUNT = """
set -e
mount -t tmpfs tmpfs "$1"
"$2" -m v2f.cli dataset make --n 12 --seed 0 --out "$1/lab.csv"
"$2" -m v2f.cli sim render --cultivar Ajwa --seed 1 --out "$1"
"$2" -m v2f.cli sim render --cultivar Barhi --seed 2 --out "$1/inside/render"
ls -A "$1" "$1/inside/render"
"""


def _can_mount() -> bool:
    if not shutil.which("unshare"):
        return False
    return subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode == 0


@pytest.mark.skipif(not _can_mount(), reason="needs a mount namespace (unshare -m)")
def test_an_out_on_a_mount_point_is_written_and_leaves_no_stage(tmp_path):
    mount = tmp_path / "volume"
    mount.mkdir()
    done = subprocess.run(
        ["unshare", "-m", "bash", "-c", ON_A_MOUNT, "bash", str(mount), sys.executable],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    listing = done.stdout.split()
    assert {"lab.csv", "lab.csv.meta.json", "rgb_left.png", "truth.json", "inside"} <= set(listing)
    assert not [name for name in listing if name.startswith(".")], listing  # no staging directory left behind
