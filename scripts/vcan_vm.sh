#!/usr/bin/env bash
# Run the `socketcan`-marked tests inside a throwaway qemu VM that has SocketCAN and a vcan0.
#
# The host kernel here has no SocketCAN, so this boots Debian's stock kernel under qemu (TCG; KVM hangs
# on these machines) with a busybox initramfs that loads the virtio/9p/CAN modules, mounts the host's
# root read-only over 9p, chroots into it, brings up vcan0 and runs
#   .venv/bin/pytest -m socketcan tests/test_*socketcan*.py
# from this checkout (only those files: collecting the whole suite under TCG takes minutes). The result code comes back through a second, writable 9p share. Exit status = the
# tests' exit status (pytest's 5, "no tests collected", is reported as a failure: these tests must run).
#
# First use installs the Debian packages qemu-system-x86, busybox-static, cpio and kmod with apt-get and
# downloads the current linux-image-*-amd64 package (~70 MB); the kernel and the initramfs are cached in
# .vm/ (git-ignored). Later runs boot in about 10 s. Whole run: well under 10 minutes (hard limit below).
#
# Usage: scripts/vcan_vm.sh [extra pytest args]     VCAN_VM_TIMEOUT=seconds (default 540)
#        VCAN_VM_BENCH="bench/x.py args": run that benchmark on vcan0 instead of the tests (its output on the
#        console and in .vm/bench.txt)
#        VCAN_VM_KEEP=DIR: copy the tests' temporary directories (records, summaries, bus captures) to DIR
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
VM="$ROOT/.vm"
PY="$ROOT/.venv/bin/python"
TIMEOUT="${VCAN_VM_TIMEOUT:-540}"
KEEP="${VCAN_VM_KEEP:-}"
BENCH="${VCAN_VM_BENCH:-}"
MODULES="virtio_ring virtio virtio_pci_modern_dev virtio_pci_legacy_dev virtio_pci netfs fscache 9pnet 9pnet_virtio 9p can can-raw can-bcm can-dev vcan"

log() { echo "vcan VM: $*" >&2; }

install_packages() {
    local missing=()
    command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
    dpkg -s busybox-static >/dev/null 2>&1 || missing+=(busybox-static)
    command -v cpio >/dev/null || missing+=(cpio)
    command -v depmod >/dev/null || missing+=(kmod)
    if [ ${#missing[@]} -gt 0 ]; then
        log "installing ${missing[*]} (apt-get)"
        apt-get update -q >/dev/null
        DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
    fi
}

build_image() {
    # Kernel + initramfs into .vm/, once.
    [ -f "$VM/vmlinuz" ] && [ -f "$VM/initrd.cpio.gz" ] && [ "$(cat "$VM/modules" 2>/dev/null)" = "$MODULES" ] \
        && return 0
    local dl="$VM/dl" pkg kver root init
    rm -rf "$dl" && mkdir -p "$dl"
    pkg=$(apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
    if [ -z "$pkg" ]; then
        apt-get update -q >/dev/null
        pkg=$(apt-cache depends linux-image-amd64 | awk '/Depends: linux-image-[0-9]/{print $2; exit}')
    fi
    [ -n "$pkg" ] || { log "cannot find Debian's linux-image-*-amd64 package"; return 1; }
    log "downloading $pkg (first use only)"
    (cd "$dl" && apt-get -o APT::Sandbox::User=root download -q "$pkg" >/dev/null)
    dpkg -x "$dl"/linux-image-*.deb "$dl/pkg"
    kver=$(ls "$dl/pkg/lib/modules" | head -1)
    depmod -b "$dl/pkg" "$kver"
    root="$dl/initramfs"
    mkdir -p "$root"/{bin,proc,sys,dev,host,out,mods}
    cp /bin/busybox "$root/bin/busybox"
    local m f
    for m in $MODULES; do
        f=$(find "$dl/pkg/lib/modules/$kver" \( -name "$m.ko" -o -name "$m.ko.xz" -o -name "$m.ko.zst" \
              -o -name "${m//-/_}.ko" -o -name "${m//-/_}.ko.xz" -o -name "${m//-/_}.ko.zst" \) | head -1)
        if [ -z "$f" ]; then
            grep -qE "/(${m}|${m//-/_})\.ko" "$dl/pkg/lib/modules/$kver/modules.builtin" \
                || { log "module $m is neither built in nor shipped in $pkg"; return 1; }
            continue
        fi
        case "$f" in
            *.xz) xz -dc "$f" > "$root/mods/$m.ko" ;;
            *.zst) zstd -qdc "$f" > "$root/mods/$m.ko" ;;
            *) cp "$f" "$root/mods/$m.ko" ;;
        esac
        echo "$m" >> "$root/mods/order"
    done
    init="$root/init"
    cat > "$init" <<'EOF'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mount -t devtmpfs dev /dev
for m in $(cat /mods/order); do insmod /mods/$m.ko || echo "vcan VM: insmod $m failed"; done
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144 hostroot /host
mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 out /out
for d in proc sys dev; do mount --bind /$d /host/$d; done
mount -t tmpfs tmpfs /host/tmp
mkdir -p /host/tmp/out && mount --bind /out /host/tmp/out
chroot /host /bin/sh /tmp/out/run.sh
poweroff -f
EOF
    chmod +x "$init"
    (cd "$root" && find . | cpio -o -H newc --quiet | gzip -1 > "$VM/initrd.cpio.gz.tmp")
    cp "$dl/pkg/boot/vmlinuz-$kver" "$VM/vmlinuz.tmp"
    mv "$VM/initrd.cpio.gz.tmp" "$VM/initrd.cpio.gz"
    mv "$VM/vmlinuz.tmp" "$VM/vmlinuz"
    echo "$MODULES" > "$VM/modules"
    rm -rf "$dl"
    log "cached kernel $kver and initramfs in .vm/"
}

main() {
    [ -x "$PY" ] || { log "no $PY: run 'make setup' first"; return 2; }
    mkdir -p "$VM"
    install_packages
    build_image
    OUT=$(mktemp -d "$VM/run.XXXXXX")
    trap 'rm -rf "$OUT"' EXIT
    local out="$OUT"
    TESTS=$(cd "$ROOT" && ls tests/test_*socketcan*.py 2>/dev/null | tr '\n' ' ')
    [ -n "$TESTS" ] || { log "no tests/test_*socketcan*.py"; return 1; }
    # The test command, run inside the chroot (the host's root, read-only; /tmp is a tmpfs). A checkout
    # under /tmp (as CI's clean clones may be) is hidden by that tmpfs, so the checkout also comes in as
    # its own read-only share, mounted at its own path when that path is not visible.
    # /dev/shm (POSIX shared memory: the telemetry ring, exort/telemetry/ring.py) is a tmpfs of its own. The
    # numba kernels run as plain Python (NUMBA_DISABLE_JIT): under TCG, importing numba and compiling or loading
    # the kernels in every process (the checkout's cache is compiled for the host's CPU) takes long enough
    # that the drive emulator misses SDO and quick-stop deadlines; these tests check the protocol, not speed.
    cat > "$out/run.sh" <<EOF
ip link add dev vcan0 type vcan && ip link set up vcan0 || echo "vcan VM: cannot create vcan0"
mkdir -p /dev/shm && mount -t tmpfs -o mode=1777 tmpfs /dev/shm || echo "vcan VM: cannot mount /dev/shm"
if [ ! -d "$ROOT/tests" ]; then
    mkdir -p "$ROOT" && mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144 repo "$ROOT" \
        || echo "vcan VM: cannot mount the checkout at $ROOT"
fi
cd "$ROOT"
export PYTHONDONTWRITEBYTECODE=1 HOME=/tmp MPLCONFIGDIR=/tmp HYPOTHESIS_STORAGE_DIRECTORY=/tmp/hypothesis
export EXORT_VCAN=vcan0 NUMBA_DISABLE_JIT=1
if [ -n "$BENCH" ]; then
    "$ROOT/.venv/bin/python" $BENCH > /tmp/out/bench.txt 2>&1
    rc=\$?
    cat /tmp/out/bench.txt
else
    "$ROOT/.venv/bin/pytest" -m socketcan -p no:cacheprovider -q -o addopts="-ra" $TESTS $*
    rc=\$?
fi
[ -n "$KEEP" ] && cp -r /tmp/pytest-of-* /tmp/out/kept 2>/dev/null
echo \$rc > /tmp/out/rc
EOF
    log "booting (TCG)"
    timeout --foreground "$TIMEOUT" qemu-system-x86_64 -accel tcg,thread=multi -cpu max -m 1024 -smp 2 -nographic -no-reboot \
        -kernel "$VM/vmlinuz" -initrd "$VM/initrd.cpio.gz" \
        -append "console=ttyS0 panic=-1 quiet" \
        -virtfs local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap \
        -virtfs "local,path=$ROOT,mount_tag=repo,security_model=none,readonly=on,multidevs=remap" \
        -virtfs "local,path=$out,mount_tag=out,security_model=none" </dev/null || log "qemu exited with $?"
    if [ ! -f "$out/rc" ]; then
        log "the tests did not finish inside the VM (no result file)"
        return 1
    fi
    if [ -n "$KEEP" ] && [ -d "$out/kept" ]; then
        mkdir -p "$KEEP" && cp -r "$out/kept/." "$KEEP/" && log "kept the tests' directories in $KEEP"
    fi
    [ -f "$out/bench.txt" ] && cp "$out/bench.txt" "$VM/bench.txt"
    local rc
    rc=$(cat "$out/rc")
    log "pytest exit status $rc"
    return "$rc"
}

main "$@"
