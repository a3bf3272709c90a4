#!/bin/sh
# Print the path of a libLLVM >= 17 for Dr.Jit's LLVM backend, installing
# Debian's libllvm19 with apt-get when none is present. Dr.Jit aborts the
# process on its first kernel with libLLVM 14-16 on these CPUs (DESIGN.md).
set -e
find_llvm() {
    for f in $(ls /usr/lib/*-linux-gnu/libLLVM*.so* /usr/lib/llvm-*/lib/libLLVM*.so* 2>/dev/null); do
        major=$(basename "$f" | sed -n 's/^libLLVM-\{0,1\}\.\{0,1\}so\{0,1\}\.\{0,1\}\([0-9][0-9]*\).*/\1/p')
        [ -n "$major" ] && [ "$major" -ge 17 ] && echo "$major $f"
    done | sort -n | tail -n 1 | cut -d' ' -f2
}
lib=$(find_llvm)
if [ -z "$lib" ]; then
    echo "ensure_llvm: no libLLVM >= 17 found; installing Debian's libllvm19" >&2
    SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
    $SUDO apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq libllvm19 >&2
    lib=$(find_llvm)
fi
[ -n "$lib" ] || { echo "ensure_llvm: could not install libLLVM >= 17" >&2; exit 1; }
echo "$lib"
