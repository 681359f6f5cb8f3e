#!/usr/bin/env bash
# The LeRobot export's test loads the dataset with lerobot's own LeRobotDataset. lerobot 0.4 (the last line for
# Python 3.11) pins torch < 2.11 and torchvision < 0.26, which the project's torch 2.14 does not meet, so it lives
# apart from the project: its pure-Python packages in $1 (a --target directory, added to PYTHONPATH only by that
# test), on the project's torch. Its video decoder, torchcodec, needs the system's FFmpeg libraries.
set -u
target=${1:?usage: ensure-lerobot.sh TARGET_DIR PYTHON}
python=${2:?usage: ensure-lerobot.sh TARGET_DIR PYTHON}
packages="lerobot==0.4.4 datasets==4.4.1 huggingface_hub==0.35.3 accelerate==1.16.0 av==15.1.0 deepdiff==9.3.0
  dill==0.4.0 draccus==0.10.0 einops==0.8.2 httpx==0.29.0 jsonlines==4.0.0 mergedeep==1.3.4 multiprocess==0.70.19
  mypy_extensions==1.2.0 orderly_set==5.5.0 pyyaml_include==1.4.1 termcolor==3.4.0 toml==0.10.2 torchcodec==1.0.0
  typing_inspect==0.9.0 xxhash==4.1.0"
if ! ldconfig -p 2>/dev/null | grep -q libavcodec; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing FFmpeg's libraries for lerobot's video decoder"
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends ffmpeg) \
      >/dev/null 2>&1 || echo "warning: apt-get could not install ffmpeg" >&2
  else
    echo "note: the LeRobot export's test needs FFmpeg's libraries: sudo apt-get install ffmpeg" >&2
  fi
fi
stamp="$target/.installed"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$packages" ]; then
  exit 0
fi
rm -rf "$target"
echo "installing lerobot's dataset loader into $target"
# shellcheck disable=SC2086  # the list is meant to split
"$python" -m pip install -q --no-deps --target "$target" $packages && printf '%s' "$packages" > "$stamp"
