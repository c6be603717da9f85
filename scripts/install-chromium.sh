#!/usr/bin/env bash
# Installs Debian's Chromium and ChromeDriver for the console's end-to-end test
# (tests/console.rs). Used by .ci/run; a machine that has both is left alone.
set -euo pipefail
if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then
    echo "chromium and chromedriver are installed"
else
    as_root=()
    [ "$(id -u)" -eq 0 ] || as_root=(sudo)
    export DEBIAN_FRONTEND=noninteractive
    # With the recommended packages (fonts among them), as the machine's own probe installed
    # it. The package lists may be missing or stale on a fresh machine.
    "${as_root[@]}" apt-get install -y chromium chromium-driver \
        || { "${as_root[@]}" apt-get update -q && "${as_root[@]}" apt-get install -y chromium chromium-driver; }
fi
/usr/bin/chromium --version
/usr/bin/chromedriver --version
