#!/usr/bin/env bash
# Emulated-board check: install the project on Debian bookworm armhf (the board's OS) the way
# docs/deploy.md tells a user to, then inside it run the unit tests, `mcr install` (the root
# is the board) with uninstall, and a 10 s lockstep SIL hover-recovery flight whose summary is
# printed; all under qemu-user-static.
#
#   deploy/check-armhf.sh [--rebuild] [--tests 'PYTEST ARGS'] [--no-tests] [--no-flight]
#
# Needs root and, from Debian's packages, debootstrap, qemu-user-static and binfmt-support
# (installed with apt-get when missing). The armhf root (debootstrap --foreign, second stage
# under qemu, Debian's python3-* packages; about 6 min) is cached in $MCR_ARMHF_CACHE
# (default /var/cache/mcr-armhf) and rebuilt when absent or with --rebuild; a change of the
# Debian package list is applied with apt inside the cached root. Each run installs the
# project afresh into a new venv.
#
# Exit status: 0 check passed; 1 check failed (install, tests, mcr install or flight);
# 2 cannot run on this machine (the missing piece is named on one line).
set -euo pipefail

# The whole script is one function, read by bash before it runs (an edit of this file during
# a run cannot change the run).
main() {
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
SRC=$(cd "$HERE/.." && pwd)
CACHE=${MCR_ARMHF_CACHE:-/var/cache/mcr-armhf}
SUITE=bookworm
ROOT="$CACHE/$SUITE-armhf"
# Compiled dependencies come from Debian (docs/deploy.md); systemd for `mcr install`;
# pytest, hypothesis and sympy (tools/derive_backstepping.py) for the check's tests. Tests of
# other dev extras (matplotlib, protobuf, MAVProxy) skip themselves without them.
DEBS=(python3 python3-venv python3-pip ca-certificates systemd
      python3-numpy python3-can python3-periphery python3-lxml python3-lz4 python3-zstandard
      python3-pytest python3-hypothesis python3-sympy python3-matplotlib)
# Left out under emulation, and said so in the output: tests of wall-clock real-time behaviour
# (deadlines, 0.2 s stall detection, SIGSTOP/SIGKILL timing, real-time SIL with a ground
# station). qemu runs the code about 10x slower than this host, so they measure the emulator.
RT_TESTS=(tests/firmware/rt/test_rt_companion_stall.py tests/firmware/rt/test_rt_realtime_sil.py
          tests/firmware/rt/test_rt_safe_outputs.py
          tests/firmware/companion/mavlink/test_mavlink_realtime_sil.py)
PYTEST_ARGS=${MCR_ARMHF_PYTEST_ARGS:-"tests -rs -p no:cacheprovider --continue-on-collection-errors $(printf -- '--ignore=%s ' "${RT_TESTS[@]}")"}
REBUILD=0 RUN_TESTS=1 RUN_FLIGHT=1

while [ $# -gt 0 ]; do
    case "$1" in
        --rebuild) REBUILD=1 ;;
        --tests) shift; PYTEST_ARGS="$1" ;;
        --no-tests) RUN_TESTS=0 ;;
        --no-flight) RUN_FLIGHT=0 ;;
        -h|--help) sed -n '2,17p' "${BASH_SOURCE[0]}"; return 0 ;;
        *) echo "check-armhf: unknown option: $1" >&2; return 2 ;;
    esac
    shift
done

t0=$(date +%s)

# ---- what the machine must have ------------------------------------------------------------
[ "$(id -u)" = 0 ] || cannot "needs root (debootstrap, chroot, binfmt_misc); run it as root or with sudo"
local missing=()
command -v debootstrap >/dev/null || missing+=(debootstrap)
command -v qemu-arm-static >/dev/null || missing+=(qemu-user-static)
command -v update-binfmts >/dev/null || missing+=(binfmt-support)
python3 -m pip --version >/dev/null 2>&1 || missing+=(python3-pip)  # builds the wheel
if [ ${#missing[@]} -gt 0 ]; then
    command -v apt-get >/dev/null \
        || cannot "missing ${missing[*]} and no apt-get to install them (Debian packages)"
    stamp; say "apt-get install ${missing[*]}"
    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
        --no-install-recommends "${missing[@]}"; } > "$CACHE.tools.log" 2>&1 \
        || cannot "apt-get install ${missing[*]} failed (log $CACHE.tools.log)"
fi
QEMU=$(command -v qemu-arm-static)
command -v unshare >/dev/null || cannot "unshare missing (apt-get install util-linux)"
BINFMT=/proc/sys/fs/binfmt_misc
if [ ! -e "$BINFMT/status" ]; then
    modprobe binfmt_misc 2>/dev/null || true
    mount -t binfmt_misc binfmt_misc "$BINFMT" 2>/dev/null \
        || cannot "binfmt_misc is not mounted and cannot be mounted at $BINFMT (a container without it? run on the host, or give the container binfmt_misc)"
fi
grep -q '^enabled' "$BINFMT/status" || cannot "binfmt_misc is disabled ($BINFMT/status)"
if [ ! -e "$BINFMT/qemu-arm" ] || ! grep -q '^enabled' "$BINFMT/qemu-arm"; then
    update-binfmts --enable qemu-arm >/dev/null 2>&1 || true
fi
[ -e "$BINFMT/qemu-arm" ] && grep -q '^enabled' "$BINFMT/qemu-arm" \
    || cannot "no enabled qemu-arm binfmt handler (update-binfmts --enable qemu-arm failed; is qemu-user-static installed?)"
HOST_CA=/etc/ssl/certs/ca-certificates.crt
[ -s "$HOST_CA" ] || cannot "host CA bundle $HOST_CA missing (apt-get install ca-certificates); pip inside the root needs it"

mkdir -p "$CACHE"
exec 9>"$CACHE/.lock"
flock -n 9 || { say "another check holds $CACHE/.lock; waiting"; flock 9; }

# ---- the root (cached) ---------------------------------------------------------------------
# The base system comes from debootstrap once; the package list is brought up to date with apt
# inside it, so adding a Debian package does not cost a new debootstrap.
base_key="$SUITE armhf minbase"
if [ "$REBUILD" = 1 ] || [ "$(cat "$ROOT/.mcr-base-key" 2>/dev/null || true)" != "$base_key" ]; then
    stamp; say "building Debian $SUITE armhf root in $ROOT (cached for later runs)"
    rm -rf "$ROOT.new"
    # Only the base here: debootstrap's resolver does not follow virtual packages
    # (python3-zstandard needs python3-cffi-backend-api-*); apt installs DEBS below.
    # shellcheck disable=SC2046
    debootstrap --foreign --arch=armhf --variant=minbase "$SUITE" "$ROOT.new" $(mirror) \
        > "$CACHE/debootstrap-1.log" 2>&1 \
        || fail_log "debootstrap first stage" "$CACHE/debootstrap-1.log"
    # With binfmt's F flag the interpreter is the host's; without it the root needs its own.
    install -D -m 755 "$QEMU" "$ROOT.new/usr/bin/qemu-arm-static"
    stamp; say "debootstrap second stage under qemu-arm"
    chroot "$ROOT.new" /debootstrap/debootstrap --second-stage > "$CACHE/debootstrap-2.log" 2>&1 \
        || fail_log "debootstrap second stage" "$CACHE/debootstrap-2.log"
    printf '%s\n' "$base_key" > "$ROOT.new/.mcr-base-key"
    rm -rf "$ROOT"
    mv "$ROOT.new" "$ROOT"
else
    stamp; say "using cached root $ROOT"
fi
cp /etc/resolv.conf "$ROOT/etc/resolv.conf" 2>/dev/null || true
if [ "$(cat "$ROOT/.mcr-debs" 2>/dev/null || true)" != "${DEBS[*]}" ]; then
    stamp; say "apt-get install in the root: ${DEBS[*]}"
    in_root /bin/sh -ec "apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends ${DEBS[*]} && apt-get clean" \
        > "$CACHE/apt.log" 2>&1 \
        || fail_log "apt-get install in the root" "$CACHE/apt.log"
    printf '%s\n' "${DEBS[*]}" > "$ROOT/.mcr-debs"
fi
in_root /bin/sh -c 'printf "root: %s, %s, %s\n" "$(. /etc/os-release; echo "$PRETTY_NAME")" "$(uname -m)" "$(python3 --version)"'

# ---- install the project by the documented path (docs/deploy.md) ---------------------------
# Workstation side: a pure-Python wheel of the project. Board side: a venv that sees Debian's
# compiled packages; pip adds the project and the pure / armv7 wheels (no compiler on the
# board: pymavlink 2.4.50 has no armv7 wheel, its sdist builds a pure wheel when there is no
# compiler; the build is kept in the root's pip cache for later runs).
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
if [ -n "${MCR_ARMHF_WHEEL:-}" ]; then
    WHEEL=$MCR_ARMHF_WHEEL  # a wheel built elsewhere (a release candidate)
    stamp; say "using the wheel $WHEEL"
else
    stamp; say "building the project wheel on the host"
    if ! (cd "$SRC" && python3 -m pip wheel --quiet --no-deps -w "$WORK/dist" .) > "$WORK/wheel.log" 2>&1; then
        cat "$WORK/wheel.log"; say "FAILED: building the wheel"; return 1
    fi
    WHEEL=$(ls "$WORK"/dist/*.whl)
fi
rm -rf "$ROOT/opt/mcr-check"
mkdir -p "$ROOT/opt/mcr-check"
cp "$WHEEL" "$ROOT/opt/mcr-check/"
# The tests run against the installed wheel, from a directory without the source packages.
cp -r "$SRC/tests" "$ROOT/opt/mcr-check/tests"
# test helpers and the repository files some tests read (not part of the wheel)
for d in tools systemd deploy; do
    if [ -d "$SRC/$d" ]; then cp -r "$SRC/$d" "$ROOT/opt/mcr-check/$d"; fi
done
mkdir -p "$ROOT/opt/mcr-check/hal/boards"  # no __init__.py: the installed hal package wins
cp "$SRC"/hal/boards/*.toml "$ROOT/opt/mcr-check/hal/boards/"
cp "$SRC/pyproject.toml" "$ROOT/opt/mcr-check/pyproject.toml"
# the board file a user would give `mcr install` (the example shipped in the source tree)
cp "$SRC/hal/boards/overo-summit.toml" "$ROOT/opt/mcr-check/board.toml"
find "$ROOT/opt/mcr-check" -name __pycache__ -prune -exec rm -rf {} +
cp "$HOST_CA" "$ROOT/etc/ssl/certs/ca-certificates.crt"

stamp; say "pip install $(basename "$WHEEL") into a --system-site-packages venv (under qemu)"
in_root /bin/sh -ec '
    rm -rf /opt/mcr/venv
    command -v gcc >/dev/null && echo "note: the root has a C compiler" || true
    python3 -m venv --system-site-packages /opt/mcr/venv
    /opt/mcr/venv/bin/pip install --quiet --disable-pip-version-check /opt/mcr-check/*.whl
    /opt/mcr/venv/bin/python - <<EOF
import importlib.metadata as md
import sys
for name in ("mcr-flight", "numpy", "python-can", "python-periphery", "pymavlink", "fastcrc",
             "mcap", "zstandard", "lz4", "lxml"):
    try:
        dist = md.distribution(name)
    except md.PackageNotFoundError:
        print(f"  {name:18s} (not installed)")
        continue
    where = "venv (pip)" if str(dist.locate_file("")).startswith(sys.prefix) else "Debian"
    print(f"  {name:18s} {dist.version:12s} {where}")
EOF
    /opt/mcr/venv/bin/mcr --version
' || { stamp; say "FAILED: installing the project in the armhf root"; return 1; }

local status=0
# ---- unit tests ----------------------------------------------------------------------------
if [ "$RUN_TESTS" = 1 ]; then
    stamp; say "pytest $PYTEST_ARGS (armv7l, under qemu)"
    [ -z "${MCR_ARMHF_PYTEST_ARGS:-}" ] \
        && say "(--ignore'd: wall-clock real-time tests, which under qemu measure the emulator)"
    # shellcheck disable=SC2086
    if in_root /bin/sh -c "cd /opt/mcr-check && exec /opt/mcr/venv/bin/python -m pytest $PYTEST_ARGS"; then
        stamp; say "tests passed"
    else
        stamp; say "FAILED: tests"; status=1
    fi
fi

# ---- mcr install, as on the board (the root is the board here), then mcr uninstall ---------
stamp; say "mcr install --board overo-summit.toml; systemd-analyze verify; mcr uninstall --purge"
if in_root /bin/bash -eo pipefail -c '
    mcr=/opt/mcr/venv/bin/mcr
    $mcr uninstall --purge > /dev/null 2>&1 || true  # what a failed earlier run left
    $mcr install --board /opt/mcr-check/board.toml | sed "s/^/  /"
    echo "  user: $(id mcr)"
    stat -c "  %A %U:%G %n" /etc/mcr /etc/mcr/board.toml /var/lib/mcr /var/lib/mcr/params.txt /var/log/mcr
    echo "  mcr.target: $(systemctl is-enabled mcr.target)"
    # the installed units against the board root'"'"'s own systemd
    SYSTEMD_LOG_LEVEL=warning systemd-analyze verify --man=no /etc/systemd/system/mcr.target \
        /etc/systemd/system/mcr-flight.service /etc/systemd/system/mcr-companion.service
    echo "  systemd-analyze verify: ok"
    $mcr uninstall --purge | sed "s/^/  /"
    test ! -e /etc/mcr && test ! -e /etc/systemd/system/mcr.target && ! id mcr 2>/dev/null
'; then
    stamp; say "install and uninstall ok"
else
    stamp; say "FAILED: mcr install / uninstall"; status=1
fi

# ---- 10 s lockstep SIL hover-recovery flight -----------------------------------------------
if [ "$RUN_FLIGHT" = 1 ]; then
    stamp; say "mcr sil --scenario hover-recovery --duration 10 (lockstep, armv7l)"
    if in_root /bin/sh -ec '
        cd /tmp
        /opt/mcr/venv/bin/mcr sil --scenario hover-recovery --duration 10 --summary /tmp/hover.json
        echo "flight summary:"
        cat /tmp/hover.json; echo
    '; then
        stamp; say "flight ran"
    else
        stamp; say "FAILED: SIL flight"; status=1
    fi
fi

stamp
if [ "$status" = 0 ]; then say "PASSED"; else say "FAILED"; fi
return "$status"
}

say() { printf 'check-armhf: %s\n' "$*"; }
cannot() { printf 'check-armhf: cannot run: %s\n' "$*" >&2; exit 2; }
stamp() { printf '[%4ss] ' "$(( $(date +%s) - t0 ))"; }
fail_log() { tail -20 "$2"; stamp; say "FAILED: $1 (log $2)"; exit 1; }

# The Debian mirror the host's apt uses (so the check goes where this machine's apt goes);
# debootstrap's own default when none is configured.
mirror() {
    local m=""
    if [ -r /etc/apt/sources.list.d/debian.sources ]; then
        m=$(awk '/^URIs:/ {print $2; exit}' /etc/apt/sources.list.d/debian.sources)
    fi
    if [ -z "$m" ] && [ -r /etc/apt/sources.list ]; then
        m=$(awk '$1 == "deb" && $2 !~ /^\[/ {print $2; exit}' /etc/apt/sources.list)
    fi
    printf '%s' "$m"
}

# Run a command in the root, in a private mount namespace so the mounts vanish with it.
in_root() {
    unshare --mount --propagation private -- /bin/sh -ec '
        root=$1; shift
        mount -t proc proc "$root/proc"
        mount --rbind /sys "$root/sys"
        mount --rbind /dev "$root/dev"
        mount -t tmpfs -o size=256m tmpfs "$root/dev/shm"
        mount -t tmpfs -o size=1g tmpfs "$root/tmp"
        exec chroot "$root" /usr/bin/env -i HOME=/root TERM=dumb LANG=C.UTF-8 \
            PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin "$@"
    ' in_root "$ROOT" "$@"
}

main "$@"
