#!/usr/bin/env python3
"""One still picture of a recording in the stock rerun viewer, run headless.

    python3 scripts/screenshots.py RECORDING.rrd BLUEPRINT.rbl OUT.png [--port P] [--wait S]
                                   [--width W]

Starts `rerun --headless` on RECORDING with BLUEPRINT at 1920x1080 (software Vulkan is
enough: Debian's mesa-vulkan-drivers), waits until the viewer has read the file and settled,
asks it for a screenshot through the SDK's ViewerClient, stops the viewer and scales the
picture down to W pixels wide (default 1600) as a palette PNG, which keeps it to a few
hundred KB. Used by scripts/screenshots.sh."""

import argparse
import os
import pathlib
import signal
import subprocess
import sys
import time


def wait_for_port(port: int, proc: subprocess.Popen, timeout: float) -> None:
    import socket

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            sys.exit(f"the viewer exited early ({proc.returncode}); see its log")
        with socket.socket() as s:
            s.settimeout(0.5)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.5)
    sys.exit(f"the viewer did not listen on port {port} within {timeout:.0f} s")


def shrink(src: pathlib.Path, dst: pathlib.Path, width: int) -> None:
    from PIL import Image

    img = Image.open(src).convert("RGB")
    if img.width > width:
        img = img.resize((width, round(img.height * width / img.width)), Image.LANCZOS)
    # 256 colours: the viewer's flat panels and text survive it, and the file shrinks 3 to 4x.
    img.quantize(colors=256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE).save(
        dst, optimize=True
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recording")
    parser.add_argument("blueprint")
    parser.add_argument("out")
    parser.add_argument("--port", type=int, default=9877)
    parser.add_argument("--wait", type=float, default=50.0, help="seconds to let the viewer load (default 50)")
    parser.add_argument("--width", type=int, default=1600)
    args = parser.parse_args()

    from rerun.experimental import ViewerClient

    out = pathlib.Path(args.out).resolve()
    # The viewer's own picture and log go beside the recording, not among the results.
    recording = pathlib.Path(args.recording).resolve()
    raw = recording.with_suffix(".raw.png")
    log = open(recording.with_suffix(".viewer.log"), "w")
    env = dict(os.environ, RERUN_ANALYTICS="0")
    proc = subprocess.Popen(
        [
            "rerun",
            "--headless",
            "--port",
            str(args.port),
            str(pathlib.Path(args.recording).resolve()),
            str(pathlib.Path(args.blueprint).resolve()),
            "--window-size",
            "1920x1080",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
        start_new_session=True,
    )
    try:
        wait_for_port(args.port, proc, 60)
        # The software renderer needs this long to read the file, lay it out and draw it.
        time.sleep(args.wait)
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{args.port}/proxy")
        raw.unlink(missing_ok=True)
        client.save_screenshot(str(raw))
        deadline = time.monotonic() + 30
        while not raw.exists() and time.monotonic() < deadline:
            time.sleep(0.5)
        if not raw.exists():
            sys.exit("the viewer wrote no screenshot")
        time.sleep(1.0)  # let the file be written out whole
    finally:
        # Only the viewer this script started (its own process group).
        try:
            os.killpg(proc.pid, signal.SIGTERM)
        except ProcessLookupError:
            pass
        proc.wait(timeout=30)
    shrink(raw, out, args.width)
    raw.unlink()
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")


if __name__ == "__main__":
    main()
