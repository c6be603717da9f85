#!/usr/bin/env bash
# The scheduling core (tandem-core) and the agents' crate (tandem-agents, where the parsers of the
# hand's wire format, recordings, the cell file and the tree live) must build without the physics,
# rendering and HTTP crates, so that they build fast and fuzz cheaply. Fails naming any that
# crept in.
set -euo pipefail
cd "$(dirname "$0")/.."
status=0
check() { # crate, then the forbidden names
  local crate=$1; shift
  local tree
  tree=$(cargo tree -p "$crate" -e normal,build --prefix none --format '{p}' | cut -d' ' -f1 | sort -u)
  for bad in "$@"; do
    if grep -qx "$bad" <<<"$tree"; then
      echo "error: $crate depends on $bad"
      status=1
    fi
  done
  echo "$crate: $(wc -l <<<"$tree") crates, none of: $*"
}
heavy=(rapier3d rapier3d-urdf parry3d rerun tiny_http wgpu hyper tokio)
check tandem-core "${heavy[@]}" k urdf-rs
check tandem-agents "${heavy[@]}"
exit $status
