#!/usr/bin/env bash
# Builds Lua 5.3 as ArduPilot's scripting engine runs it: 32-bit integers and 32-bit floats
# (LUA_32BITS), no compatibility libraries. The source is Debian's lua5.3 source package, fetched
# with apt through a private deb-src list (the machine's apt configuration is left alone; apt checks
# the signed Sources index and the file hashes). Output: build/lua32/bin/{lua,luac}, used by
# tests/python/test_lua_script.py. Idempotent: a rerun with the binaries in place and this script
# unchanged does nothing.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="$root/build/lua32"
stamp="$out/.stamp"
self_hash=$(sha1sum "${BASH_SOURCE[0]}" | cut -d' ' -f1)
if [ -x "$out/bin/lua" ] && [ -x "$out/bin/luac" ] && [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$self_hash" ]; then
  exit 0
fi

sudo_cmd=""; [ "$(id -u)" -ne 0 ] && sudo_cmd="sudo"
need=()
for p in gcc make libc6-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || need+=("$p")
done
if [ ${#need[@]} -gt 0 ]; then
  echo "build-lua32: installing ${need[*]}"
  $sudo_cmd apt-get update -qq
  $sudo_cmd env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}"
fi

# The Debian mirror and release this machine already uses, for the matching source package.
codename=$(. /etc/os-release && echo "${VERSION_CODENAME:-bookworm}")
mirror=$(grep -hsE '^(URIs:|deb )' /etc/apt/sources.list.d/*.sources /etc/apt/sources.list.d/*.list \
           /etc/apt/sources.list 2>/dev/null | grep -oE 'https?://[^ ]*debian/?' | grep -v security | head -n1 || true)
mirror="${mirror:-http://deb.debian.org/debian}"

apt_dir="$out/apt"
rm -rf "$apt_dir"
mkdir -p "$apt_dir/lists/partial" "$apt_dir/cache/archives/partial" "$apt_dir/src"
echo "deb-src $mirror $codename main" > "$apt_dir/sources.list"
apt_opts=(-o "Dir::Etc::SourceList=$apt_dir/sources.list" -o "Dir::Etc::SourceParts=$apt_dir/none"
          -o "Dir::State::Lists=$apt_dir/lists" -o "Dir::Cache=$apt_dir/cache" -o "APT::Sandbox::User=root"
          -o "Debug::NoLocking=1")
echo "build-lua32: fetching Debian's lua5.3 source ($mirror $codename)"
apt-get "${apt_opts[@]}" -qq update
(cd "$apt_dir/src" && apt-get "${apt_opts[@]}" -qq source --download-only lua5.3 >/dev/null)
orig=$(ls "$apt_dir"/src/lua5.3_*.orig.tar.gz | head -n1)

src="$out/src"
rm -rf "$src"
mkdir -p "$src"
tar -xzf "$orig" -C "$src" --strip-components=1
# Upstream's posix target, with the compiler flags replaced: LUA_32BITS as ArduPilot defines it,
# and no LUA_COMPAT_5_2 (it would add bit32 and math.pow, which a script must not rely on).
make -C "$src/src" -j1 -s posix AR="ar rc" CFLAGS="-O2 -std=gnu99 -Wall -DLUA_32BITS -DLUA_USE_POSIX" >/dev/null
mkdir -p "$out/bin"
install -m 0755 "$src/src/lua" "$out/bin/lua"
install -m 0755 "$src/src/luac" "$out/bin/luac"
"$out/bin/lua" -e 'assert(math.maxinteger == 0x7fffffff and string.packsize("n") == 4, "not a 32-bit build")'
rm -rf "$apt_dir"
echo "$self_hash" > "$stamp"
echo "build-lua32: $out/bin/lua ($("$out/bin/lua" -v 2>&1), 32-bit integers and floats)"
