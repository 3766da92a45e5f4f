#!/usr/bin/env bash
# Installs (or with --uninstall removes) the obqac stack on the robot's companion computer:
# the obqac user, the binaries, the units (the bridge of /etc/obqac/obqac.toml's [robot] kind:
# obqac-bridge for "go1", obqac-go2-bridge for "go2"), the udev rule that lets the obqac group hold a CPU
# latency request (/dev/cpu_dma_latency), /etc/obqac/obqac.toml and the Foxglove layout
# (/etc/obqac/foxglove-layout.json, to import into Foxglove). Idempotent.
# Usage: sudo systemd/install.sh [--bin-dir target/release] [--uninstall]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
bin_dir="$here/../target/release"
prefix=/usr/local/bin
units=(obqac-gps.service obqac-imu.service obqac-bridge.service obqac-go2-bridge.service obqac-controller.service obqac-live.service obqac-ros2.service obqac.target)
bins=(obqac obqac-train obqac-gps obqac-imu obqac-bridge obqac-go2-bridge obqac-controller obqac-live obqac-ros2)
target_dropin=/etc/systemd/system/obqac.target.d/robot.conf
udev_rule=99-obqac-cpu-dma-latency.rules
uninstall=0
while [ $# -gt 0 ]; do
  case "$1" in
    --bin-dir) bin_dir="$2"; shift 2 ;;
    --uninstall) uninstall=1; shift ;;
    -h|--help) sed -n 2,4p "$0"; exit 0 ;;
    *) echo "unknown argument $1" >&2; exit 2 ;;
  esac
done
[ "$(id -u)" = 0 ] || { echo "run as root" >&2; exit 1; }

if [ "$uninstall" = 1 ]; then
  systemctl disable --now obqac.target 2>/dev/null || true
  for u in "${units[@]}"; do systemctl stop "$u" 2>/dev/null || true; rm -f "/etc/systemd/system/$u"; done
  rm -f "$target_dropin"
  for b in "${bins[@]}"; do rm -f "$prefix/$b"; done
  rm -f "/etc/udev/rules.d/$udev_rule"
  udevadm control --reload 2>/dev/null || true
  systemctl daemon-reload
  echo "removed units, binaries and the udev rule; kept /etc/obqac, /var/lib/obqac and the obqac user"
  exit 0
fi

for b in "${bins[@]}"; do
  [ -x "$bin_dir/$b" ] || { echo "missing $bin_dir/$b: build with cargo build --release --workspace --bins first" >&2; exit 1; }
done
getent group obqac >/dev/null || groupadd --system obqac
id obqac >/dev/null 2>&1 || useradd --system --gid obqac --groups dialout --home-dir /var/lib/obqac --shell /usr/sbin/nologin obqac
usermod -a -G dialout obqac
for b in "${bins[@]}"; do install -m 0755 "$bin_dir/$b" "$prefix/$b"; done
install -d -m 0750 -o root -g obqac /etc/obqac
install -m 0644 "$here/foxglove-layout.json" /etc/obqac/foxglove-layout.json
[ -f /etc/obqac/obqac.toml ] || install -m 0640 -o root -g obqac "$here/obqac.toml" /etc/obqac/obqac.toml
"$prefix/obqac" config check /etc/obqac/obqac.toml
install -d -m 0750 -o obqac -g obqac /var/lib/obqac /var/lib/obqac/recordings
for u in "${units[@]}"; do install -m 0644 "$here/$u" "/etc/systemd/system/$u"; done
# The group exists now (the rule names it): apply the rule to the present device at once.
install -m 0644 "$here/$udev_rule" "/etc/udev/rules.d/$udev_rule"
if command -v udevadm >/dev/null; then
  udevadm control --reload || true
  udevadm trigger --action=change /dev/cpu_dma_latency 2>/dev/null || true
fi
# [robot] kind (default "go1") picks the bridge that obqac.target starts.
kind=$(awk -F'"' '/^\[/{s=$0} s=="[robot]" && /^kind *=/{print $2}' /etc/obqac/obqac.toml)
case "${kind:-go1}" in
  go1) bridge=obqac-bridge.service; other=obqac-go2-bridge.service; rm -f "$target_dropin" ;;
  go2)
    bridge=obqac-go2-bridge.service; other=obqac-bridge.service
    install -d -m 0755 "$(dirname "$target_dropin")"
    printf '[Unit]\nWants=\nWants=obqac-gps.service obqac-imu.service %s obqac-controller.service obqac-live.service\n' \
      "$bridge" > "$target_dropin"
    ;;
  *) echo "unknown [robot] kind \"$kind\" in /etc/obqac/obqac.toml" >&2; exit 2 ;;
esac
systemctl daemon-reload
systemctl disable --now "$other" 2>/dev/null || true
systemctl enable obqac.target obqac-gps.service obqac-imu.service "$bridge" obqac-controller.service obqac-live.service
echo "installed for the ${kind:-go1} ($bridge); start with: systemctl start obqac.target (the ROS 2 face is optional: systemctl enable --now obqac-ros2)"
