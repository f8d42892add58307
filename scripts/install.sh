#!/usr/bin/env bash
# Installs stairdog on the robot:
#   PREFIX/bin        the release binaries (stairdog and the five control services; not the
#                     simulator, which needs MuJoCo and has no place on the robot)
#   ETC               the configuration: stairdog.toml (orchestrator/config/robot.toml with its
#                     paths rewritten to ETC), robot.toml, can_driver.toml, estimator.toml,
#                     contact_terrain.toml, gait_planner.toml, mpc_solver.toml
#   UNIT_DIR          stairdog.service (deploy/systemd/, paths filled in)
#   SYSUSERS_DIR      stairdog.conf, the dedicated user and group (systemd-sysusers)
#   UDEV_DIR          60-stairdog-cpu-latency.rules: the group may hold the CPU latency limit
# A changed configuration file that is already there is kept as FILE.old.
# Then, as root on the robot: systemd-sysusers; systemctl daemon-reload;
# udevadm control --reload; udevadm trigger --action=change /sys/class/misc/cpu_dma_latency;
# systemctl enable --now stairdog (or pass --activate).
set -euo pipefail
usage() {
    cat <<USAGE
usage: scripts/install.sh [--prefix P] [--etc DIR] [--unit-dir DIR] [--sysusers-dir DIR]
                          [--udev-dir DIR] [--binaries DIR] [--activate]
  --prefix P          binaries into P/bin (default /usr/local)
  --etc DIR           configuration directory (default /etc/stairdog)
  --unit-dir DIR      systemd unit directory (default /etc/systemd/system)
  --sysusers-dir DIR  sysusers.d directory (default /etc/sysusers.d)
  --udev-dir DIR      udev rules directory (default /etc/udev/rules.d)
  --binaries DIR      install the binaries already built in DIR (default: build them with
                      cargo build --release into the target directory)
  --activate          create the user, apply the udev rule, reload systemd and enable + start
                      stairdog.service
USAGE
}
cd "$(dirname "${BASH_SOURCE[0]}")/.."
root=$(pwd)
prefix=/usr/local
etc=/etc/stairdog
unit_dir=/etc/systemd/system
sysusers_dir=/etc/sysusers.d
udev_dir=/etc/udev/rules.d
binaries=
activate=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --prefix) prefix=${2:?--prefix needs a directory}; shift 2 ;;
        --etc) etc=${2:?--etc needs a directory}; shift 2 ;;
        --unit-dir) unit_dir=${2:?--unit-dir needs a directory}; shift 2 ;;
        --sysusers-dir) sysusers_dir=${2:?--sysusers-dir needs a directory}; shift 2 ;;
        --udev-dir) udev_dir=${2:?--udev-dir needs a directory}; shift 2 ;;
        --binaries) binaries=${2:?--binaries needs a directory}; shift 2 ;;
        --activate) activate=1; shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "install.sh: unknown argument $1" >&2; usage >&2; exit 2 ;;
    esac
done
# Absolute paths: they are written into the deployment and the unit.
abs() { mkdir -p "$1" && (cd "$1" && pwd); }
prefix=$(abs "$prefix"); etc=$(abs "$etc")

bins=(stairdog can_driver estimator contact_terrain gait_planner mpc_solver)
if [[ -z "$binaries" ]]; then
    # No default features: the robot's stairdog does not link the simulator (MuJoCo), which
    # only `stairdog profile --single-process` needs.
    cargo build --release --locked --no-default-features -p orchestrator -p can_driver -p estimator \
        -p contact_terrain -p gait_planner -p mpc_solver
    binaries="${CARGO_TARGET_DIR:-$root/target}/release"
fi
mkdir -p "$prefix/bin"
for b in "${bins[@]}"; do
    [[ -x "$binaries/$b" ]] || { echo "install.sh: $binaries/$b not built" >&2; exit 1; }
    install -m 0755 "$binaries/$b" "$prefix/bin/$b"
done

# Source file -> installed name (the name each binary looks for in ETC, see README).
configs=(
    "services/robot/config/cyberdog2.toml:robot.toml"
    "services/can_driver/config/robot.toml:can_driver.toml"
    "services/estimator/config/estimator.toml:estimator.toml"
    "services/contact_terrain/config/contact_terrain.toml:contact_terrain.toml"
    "services/gait_planner/config/planner.toml:gait_planner.toml"
    "services/mpc_solver/config/mpc.toml:mpc_solver.toml"
)
put() { # put SOURCE_FILE DEST: keeps a changed existing DEST as DEST.old
    if [[ -f "$2" ]] && ! cmp -s "$1" "$2"; then cp -p "$2" "$2.old"; fi
    install -m 0644 "$1" "$2"
}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cp orchestrator/config/robot.toml "$tmp/stairdog.toml"
for c in "${configs[@]}"; do
    src=${c%%:*}; dst=${c##*:}
    put "$src" "$etc/$dst"
    # The deployment names its files relative to orchestrator/config/.
    sed -i "s|\"\\.\\./\\.\\./$src\"|\"$etc/$dst\"|" "$tmp/stairdog.toml"
done
if grep -n '"\.\./' "$tmp/stairdog.toml" >&2; then
    echo "install.sh: the deployment names a file install.sh does not install (above)" >&2
    exit 1
fi
put "$tmp/stairdog.toml" "$etc/stairdog.toml"
"$prefix/bin/stairdog" up --check --config "$etc/stairdog.toml"

mkdir -p "$unit_dir" "$sysusers_dir" "$udev_dir"
sed -e "s|@BINDIR@|$prefix/bin|g" -e "s|@ETC@|$etc|g" deploy/systemd/stairdog.service \
    > "$tmp/stairdog.service"
put "$tmp/stairdog.service" "$unit_dir/stairdog.service"
put deploy/systemd/stairdog.sysusers "$sysusers_dir/stairdog.conf"
put deploy/udev/60-stairdog-cpu-latency.rules "$udev_dir/60-stairdog-cpu-latency.rules"
echo "installed: $prefix/bin/{${bins[*]// /,}}, $etc/, $unit_dir/stairdog.service, $sysusers_dir/stairdog.conf, $udev_dir/60-stairdog-cpu-latency.rules"

if [[ $activate == 1 ]]; then
    systemd-sysusers "$sysusers_dir/stairdog.conf"
    udevadm control --reload
    udevadm trigger --action=change /sys/class/misc/cpu_dma_latency
    systemctl daemon-reload
    systemctl enable --now stairdog.service
else
    echo "to start it: systemd-sysusers && udevadm control --reload && udevadm trigger --action=change /sys/class/misc/cpu_dma_latency && systemctl daemon-reload && systemctl enable --now stairdog"
fi
