#!/usr/bin/env bash
# Install the MuJoCo 3.17.0 shared library (the exact version mujoco-rs 7.0.0 binds) into
# third_party/mujoco/lib/ from the official PyPI wheel. Idempotent: a verified install returns at once.
# Only the `sim` package links MuJoCo; .cargo/config.toml points MUJOCO_DYNAMIC_LINK_DIR here.
set -euo pipefail

readonly VERSION="3.17.0"
readonly WHEEL_SHA256="d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874"
readonly LIB_SHA256="23496b023ee80fb61ab71167e94bc649f9941710fde96b18bb8204fb332523ad"
readonly LIB_NAME="libmujoco.so.${VERSION}"

repo_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
lib_dir="${repo_root}/third_party/mujoco/lib"
lib_file="${lib_dir}/${LIB_NAME}"

die() { echo "fetch-mujoco: error: $*" >&2; exit 1; }

sha_of() { sha256sum "$1" | cut -d' ' -f1; }

link_and_report() {
    ln -sfn "${LIB_NAME}" "${lib_dir}/libmujoco.so"
    echo "fetch-mujoco: MuJoCo ${VERSION} ready in ${lib_dir}"
}

# Fast path: already installed and intact.
if [[ -f "${lib_file}" ]] && [[ "$(sha_of "${lib_file}")" == "${LIB_SHA256}" ]]; then
    link_and_report
    exit 0
fi

command -v sha256sum >/dev/null || die "sha256sum not found"
command -v unzip >/dev/null || die "unzip not found (apt-get install unzip)"
pip_cmd=""
if command -v pip3 >/dev/null; then pip_cmd="pip3"; elif command -v pip >/dev/null; then pip_cmd="pip"; fi
[[ -n "${pip_cmd}" ]] || die "pip not found: it is needed to download the mujoco==${VERSION} wheel from PyPI"

tmp="$(mktemp -d)"
trap 'rm -rf "${tmp}"' EXIT

echo "fetch-mujoco: downloading mujoco==${VERSION} wheel from PyPI ..."
if ! "${pip_cmd}" download --quiet --no-deps --only-binary=:all: --python-version 3.11 \
    --platform manylinux_2_28_x86_64 "mujoco==${VERSION}" -d "${tmp}" >"${tmp}/pip.log" 2>&1; then
    cat "${tmp}/pip.log" >&2
    die "could not download mujoco==${VERSION} from the package registry (network or index unreachable?)"
fi

shopt -s nullglob
wheels=("${tmp}"/mujoco-"${VERSION}"-*.whl)
[[ ${#wheels[@]} -eq 1 ]] || die "expected exactly one mujoco-${VERSION} wheel, found ${#wheels[@]}"
wheel="${wheels[0]}"

got="$(sha_of "${wheel}")"
[[ "${got}" == "${WHEEL_SHA256}" ]] \
    || die "wheel sha256 mismatch for $(basename "${wheel}"): expected ${WHEEL_SHA256}, got ${got}"

unzip -q -o "${wheel}" "mujoco/${LIB_NAME}" -d "${tmp}/x" || die "wheel does not contain mujoco/${LIB_NAME}"
got="$(sha_of "${tmp}/x/mujoco/${LIB_NAME}")"
[[ "${got}" == "${LIB_SHA256}" ]] \
    || die "library sha256 mismatch for ${LIB_NAME}: expected ${LIB_SHA256}, got ${got}"

mkdir -p "${lib_dir}"
# Install atomically so an interrupted run never leaves a half-written library behind.
cp "${tmp}/x/mujoco/${LIB_NAME}" "${lib_file}.partial"
chmod 0644 "${lib_file}.partial"
mv -f "${lib_file}.partial" "${lib_file}"
link_and_report
