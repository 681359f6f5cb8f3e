#!/usr/bin/env bash
# The report's browser test drives Debian's Chromium (playwright, with its executable path). Install it when we can,
# else say how; playwright's own browser download is never used.
set -u
if command -v chromium >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing Chromium for the report's browser test"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver) >/dev/null 2>&1 \
    && exit 0
  echo "warning: apt-get could not install chromium" >&2
fi
echo "note: the report's browser test needs: sudo apt-get install chromium chromium-driver" >&2
exit 0
