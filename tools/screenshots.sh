#!/usr/bin/env bash
# make screenshots: the README's pictures (docs/window_2d.png, window_3d.png, failure.png, viewer.png),
# from real windows on an X server (Xvfb). Needs xvfb-run, xdotool, ImageMagick and Chromium; as root on
# Debian/Ubuntu it installs them with apt-get, otherwise it says what to install and stops.
set -euo pipefail
cd "$(dirname "$0")/.."
PY="${PY:-.venv/bin/python}"
OUT="${OUT:-docs}"
CHROMIUM="${CHROMIUM:-$(command -v chromium || command -v chromium-browser || echo chromium)}"

missing=()
for tool in xvfb-run xdotool import convert "$CHROMIUM"; do
    command -v "$tool" >/dev/null 2>&1 || missing+=("$tool")
done
if ((${#missing[@]})); then
    if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null 2>&1; then
        echo "screenshots: installing xvfb xdotool imagemagick chromium (missing: ${missing[*]})"
        apt-get update -q >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q xvfb xdotool imagemagick chromium >/dev/null
        CHROMIUM="$(command -v chromium || command -v chromium-browser)"
    else
        echo "screenshots: missing ${missing[*]}; install xvfb, xdotool, imagemagick and chromium" \
             "(Debian: sudo apt-get install xvfb xdotool imagemagick chromium)" >&2
        exit 1
    fi
fi
export RERUN_ANALYTICS=off SDL_AUDIODRIVER=dummy
# the teleop window is 960 x 640: a screen of that size is a picture of the window alone
xvfb-run -a -s "-screen 0 960x640x24" "$PY" tools/screenshots.py window --out "$OUT"
xvfb-run -a -s "-screen 0 1280x900x24" "$PY" tools/screenshots.py viewer --out "$OUT" --chromium "$CHROMIUM"
ls -l "$OUT"/window_2d.png "$OUT"/window_3d.png "$OUT"/failure.png "$OUT"/viewer.png
