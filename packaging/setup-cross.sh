#!/usr/bin/env bash
# Installs what `smafmu build` needs to build every platform's binary (and, with --wine,
# what the test command needs to run the win64 ones). Idempotent: the second run only
# checks, in about a second. Called by packaging/main.sh and tests/run.sh; needs root
# (or sudo) for the Debian packages, rustup, and python3 (3.11) for the venv.
#
#   Debian packages  gcc-mingw-w64-x86-64 (the win64 linker), llvm (llvm-lipo joins the two
#                    macOS slices; llvm-objdump reads Mach-O in the tests), binutils (objdump,
#                    nm); with --wine also wine64
#   rustup targets   x86_64-pc-windows-gnu, x86_64-apple-darwin, aarch64-apple-darwin
#   .venv            the ziglang wheel (packaging/requirements-cross.txt): zig links the
#                    linux64 binaries against glibc 2.17
#   target/cross/    cargo-zigbuild (pinned, --locked) and a macOS "SDK" that holds only
#                    libSystem.tbd, taken from the ziglang wheel (rust-lld links against it)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
cross="$target/cross"
zigbuild_version=0.25.0
wine=0
for a in "$@"; do
  case "$a" in
    --wine) wine=1 ;;
    *) echo "usage: $0 [--wine]" >&2; exit 2 ;;
  esac
done
t0=$SECONDS

# ---- Debian packages
pkgs=(gcc-mingw-w64-x86-64 llvm binutils)
[ "$wine" = 1 ] && pkgs+=(wine64)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "==> apt-get install ${missing[*]}"
  sudo=()
  if [ "$(id -u)" != 0 ]; then
    command -v sudo >/dev/null || { echo "setup-cross: install ${missing[*]} (as root)" >&2; exit 1; }
    sudo=(sudo)
  fi
  "${sudo[@]}" apt-get update -qq
  DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# ---- rustup targets of the active toolchain
targets=(x86_64-pc-windows-gnu x86_64-apple-darwin aarch64-apple-darwin)
have="$(cd "$root" && rustup target list --installed)"
for t in "${targets[@]}"; do
  grep -qx "$t" <<<"$have" || (cd "$root" && rustup target add "$t")
done

# ---- the ziglang wheel in .venv (its own stamp: tests/venv.sh keeps what it does not list)
py="$(command -v python3.11 || command -v python3)"
venv="$root/.venv"
req="$root/packaging/requirements-cross.txt"
stamp="$venv/.cross-requirements.sha256"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [ ! -x "$venv/bin/python" ] || [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
  echo "==> installing $(grep -v '^#' "$req" | tr '\n' ' ')into $venv"
  [ -x "$venv/bin/python" ] || "$py" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -r "$req"
  echo "$want" > "$stamp"
fi

# ---- cargo-zigbuild, pinned, in target/cross/bin (not in ~/.cargo)
if [ "$("$cross/bin/cargo-zigbuild" --version 2>/dev/null)" != "cargo-zigbuild $zigbuild_version" ]; then
  echo "==> cargo install cargo-zigbuild $zigbuild_version into $cross (about 2 minutes)"
  cargo install -q --locked --root "$cross" cargo-zigbuild --version "$zigbuild_version"
fi

# ---- the macOS "SDK": zig's libSystem.tbd lists arm64e/arm64e.x1 but no plain arm64, which
# LLVM's text-stub reader needs, so those two target names are rewritten
zigdir="$("$venv/bin/python" -c 'import ziglang, os; print(os.path.dirname(ziglang.__file__))')"
sdk="$cross/macsdk/usr/lib"
tbd="$sdk/libSystem.tbd"
if [ ! -s "$tbd" ] || [ "$zigdir/lib/libc/darwin/libSystem.tbd" -nt "$tbd" ]; then
  mkdir -p "$sdk"
  sed 's/arm64e\.x1-macos/arm64-macos/g; s/arm64e\.x1-maccatalyst/arm64-maccatalyst/g' \
    "$zigdir/lib/libc/darwin/libSystem.tbd" > "$tbd.tmp"
  mv "$tbd.tmp" "$tbd"
  for l in libc libm libiconv libresolv; do ln -sf libSystem.tbd "$sdk/$l.tbd"; done
fi

echo "==> cross-build tools ready ($((SECONDS - t0)) s): mingw-w64, llvm, $("$venv/bin/python" -m ziglang version | sed 's/^/zig /'), cargo-zigbuild $zigbuild_version$([ "$wine" = 1 ] && echo ", wine64")"
