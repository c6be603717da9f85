#!/usr/bin/env bash
# Installs the rerun CLI and Python SDK (0.36.3, the version the crate links) from PyPI, with
# what the recording read-back needs (pyarrow, numpy). Used by .ci/run; telemetry is turned off.
set -euo pipefail
if rerun --version 2>/dev/null | grep -q "0\.36\.3"; then
    echo "rerun 0.36.3 is installed"
else
    python3 -m pip install --quiet --disable-pip-version-check "rerun-sdk==0.36.3" pyarrow numpy
fi
# `python3 -m pip` skips pyenv's rehash hook; the CLI lands in the interpreter's scripts dir.
command -v pyenv >/dev/null 2>&1 && pyenv rehash || true
PATH="$(python3 -c 'import sysconfig; print(sysconfig.get_path("scripts"))'):$PATH"
rerun analytics disable >/dev/null 2>&1 || true
rerun --version
