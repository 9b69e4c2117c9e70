#!/usr/bin/env bash
# Checks the unit files with `systemd-analyze verify` (exit 0 only if it reports nothing).
# ExecStart= must name an existing executable for verify: the copies checked here point it at
# $SEAD_BIN (default: the built daemon if present, else /bin/true); everything else is
# checked as shipped. verify exits 0 even when it warns (unknown key, unparsable value), so
# any message naming one of our units is a failure. $UNIT_DIR (default: this directory) lets
# a test point it at a broken copy to see it fail. The systemd-networkd files (network/) have
# no offline checker in systemd 252; they are checked when networkd loads them.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
units="${UNIT_DIR:-$here}"
if ! command -v systemd-analyze >/dev/null; then
  echo "systemd-analyze not installed: cannot verify (apt-get install systemd)" >&2
  exit 2
fi
bin="${SEAD_BIN:-}"
if [ -z "$bin" ]; then
  for b in "$here/../target/release/sead" "$here/../target/debug/sead" /bin/true; do
    [ -x "$b" ] && { bin="$(realpath "$b")"; break; }
  done
fi
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for unit in sead.service sead@.service; do
  sed "s|^ExecStart=/usr/bin/sead|ExecStart=$bin|" "$units/$unit" > "$tmp/$unit"
done
# A template is verified through an instance.
cp "$tmp/sead@.service" "$tmp/sead@robot1.service"
out="$(cd "$tmp" && SYSTEMD_LOG_LEVEL=notice systemd-analyze verify --man=no \
  "$tmp/sead.service" "$tmp/sead@robot1.service" 2>&1)" || true
# Messages about the host (other units, no running systemd in containers) are not ours.
ours="$(printf '%s\n' "$out" | grep -E 'sead(@[a-z0-9]+)?\.service' || true)"
if [ -n "$ours" ]; then
  printf '%s\n' "$ours" >&2
  echo "systemd-analyze verify: FAILED" >&2
  exit 1
fi
echo "systemd-analyze verify: sead.service and sead@.service clean (ExecStart=$bin)"
