#!/usr/bin/env bash
# Fetches example-robot-data 6.0.0's Panda description (Apache-2.0) from PyPI for the
# third-party URDF test in tests/kinematics.rs. It lands in target/erd/, never in git.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=target/erd
prefix=cmeel.prefix/share/example-robot-data/robots/panda_description
if [ -f "$dest/$prefix/urdf/panda.urdf" ]; then
    echo "already present: $dest/$prefix"
    exit 0
fi
mkdir -p "$dest"
pip download --no-deps --only-binary=:all: example-robot-data==6.0.0 -d "$dest"
wheel=$(ls "$dest"/example_robot_data-6.0.0-*.whl | head -n 1)
# Only the Panda folder; a wheel is a zip archive.
python3 - "$wheel" "$dest" "$prefix/" <<'PY'
import sys, zipfile
wheel, dest, prefix = sys.argv[1:]
with zipfile.ZipFile(wheel) as z:
    names = [n for n in z.namelist() if n.startswith(prefix)]
    if not names:
        sys.exit(f"{prefix} not found in {wheel}")
    z.extractall(dest, names)
print(f"extracted {len(names)} files into {dest}/{prefix}")
PY
