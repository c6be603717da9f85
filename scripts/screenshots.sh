#!/usr/bin/env bash
# The pictures in docs/: the main job's recording in the stock rerun viewer (start, middle and
# end of the episode) and the worker's console in headless Chromium.
#
#   bash scripts/screenshots.sh            # writes docs/viewer{,-start,-middle,-end}.png, docs/console.png
#   MESHES=1 bash scripts/screenshots.sh   # the Panda from example-robot-data's meshes (fetched
#                                          # into target/erd, never committed)
#   SKIP_CONSOLE=1 ...                     # the viewer pictures only
#
# Needs: the rerun CLI and SDK (scripts/install-rerun.sh), Pillow, software Vulkan (Debian's
# mesa-vulkan-drivers; installed here when missing and running as root), and for the console
# Chromium (scripts/install-chromium.sh). Each viewer picture takes about a minute: the
# headless viewer renders on the CPU.
set -euo pipefail
cd "$(dirname "$0")/.."
work=target/screenshots
port=${PORT:-9877}
wait_s=${WAIT:-50}
mkdir -p "$work" docs

bash scripts/install-rerun.sh >/dev/null
PATH="$(python3 -c 'import sysconfig; print(sysconfig.get_path("scripts"))'):$PATH"
python3 -c "import PIL" 2>/dev/null || python3 -m pip install --quiet --disable-pip-version-check pillow
if ! ls /usr/share/vulkan/icd.d/lvp_icd*.json >/dev/null 2>&1; then
    if [ "$(id -u)" -eq 0 ]; then
        apt-get update -q && apt-get install -y mesa-vulkan-drivers
    else
        echo "no software Vulkan driver: sudo apt-get install mesa-vulkan-drivers" >&2
        exit 1
    fi
fi
if [ "${MESHES:-0}" = 1 ]; then
    bash scripts/fetch-example-robot-data.sh
    export TANDEM_PANDA_MESHES=$PWD/target/erd
fi

# The main job, as the README runs it.
cargo build --release --quiet
bin=${CARGO_TARGET_DIR:-target}/release/tandem
"$bin" run --json --rrd "$work/episode.rrd" --journal "$work/episode.jsonl" >"$work/run.json"
makespan=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["makespan_s"])' "$work/run.json")
echo "episode: makespan $makespan s"

# The layout for stills: the user's blueprint, its side panels folded, following the end of
# what is loaded. Each still loads the recording cut at its moment.
python3 viewer-config/make_blueprint.py --still "$work/still.rbl" >/dev/null
cut() { # cut SECONDS NAME: the recording up to SECONDS, as $work/NAME.rrd
    local dir="$work/split-$2"
    rm -rf "$dir" && mkdir -p "$dir"
    local ns
    ns=$(python3 -c 'import sys; print(int(float(sys.argv[1]) * 1e9))' "$1")
    rerun rrd split --timeline sim_time -t "$ns" -o "$dir" "$work/episode.rrd" 2>/dev/null
    # The first part is [0, SECONDS).
    mv "$(ls "$dir"/*.rrd | sort | head -n 1)" "$work/$2.rrd"
}
# Start: 10 s in, the worker's first reaches, during which the monitor holds the robot.
cut 10 start
# Middle: half-way, both agents at work, the plan re-made after the delays.
cut "$(python3 -c "print(round($makespan / 2, 1))")" middle
shot() {
    python3 scripts/screenshots.py "$1" "$work/still.rbl" "$2" --port "$port" --wait "$wait_s"
}
shot "$work/start.rrd" docs/viewer-start.png
shot "$work/middle.rrd" docs/viewer-middle.png
shot "$work/episode.rrd" docs/viewer-end.png
cp docs/viewer-end.png docs/viewer.png

if [ "${SKIP_CONSOLE:-0}" != 1 ]; then
    # The console's end-to-end test drives Chromium through a real episode and keeps its
    # last picture (console-e2e/console.png in the target folder).
    bash scripts/install-chromium.sh >/dev/null
    TANDEM_REQUIRE_BROWSER=1 cargo test --release --quiet --test console >/dev/null
    python3 - "${CARGO_TARGET_DIR:-target}/console-e2e/console.png" docs/console.png <<'PY'
import sys
from PIL import Image
from PIL import ImageChops
img = Image.open(sys.argv[1]).convert("RGB")
# The page is shorter than the browser window: cut the empty page colour below it.
bg = Image.new("RGB", img.size, img.getpixel((img.width - 1, img.height - 1)))
box = ImageChops.difference(img, bg).getbbox()
if box:
    img = img.crop((0, 0, img.width, min(img.height, box[3] + 16)))
if img.width > 1600:
    img = img.resize((1600, round(img.height * 1600 / img.width)), Image.LANCZOS)
img.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(sys.argv[2], optimize=True)
print(f"wrote {sys.argv[2]}")
PY
fi
ls -l docs/*.png
