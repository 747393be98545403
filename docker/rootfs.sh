#!/bin/sh
# Build a minimal Debian bookworm root filesystem with python3 and python3-venv as a tarball (default
# build/base/rootfs.tar), from the Debian mirror this machine's apt already uses, with mmdebstrap
# (installed with apt-get when missing). No container registry is involved. Needs root.
# DEBIAN_MIRROR=URL overrides the mirror; the output appears whole (temporary name, then renamed).
set -eu
out=${1:-build/base/rootfs.tar}
suite=bookworm

# The first enabled "deb" source of $suite in /etc/apt (deb822 .sources files, then one-line .list files).
detect_mirror() {
  for f in /etc/apt/sources.list.d/*.sources; do
    [ -f "$f" ] || continue
    awk -v s="$suite" '
      function flush() { if (uri != "" && suite_ok && deb && enabled) { print uri; exit } uri = ""; suite_ok = 0; deb = 0; enabled = 1 }
      BEGIN { enabled = 1 }
      /^[ \t]*$/ { flush(); next }
      tolower($1) == "types:" { for (i = 2; i <= NF; i++) if ($i == "deb") deb = 1 }
      tolower($1) == "uris:" { uri = $2 }
      tolower($1) == "suites:" { for (i = 2; i <= NF; i++) if ($i == s) suite_ok = 1 }
      tolower($1) == "enabled:" { enabled = (tolower($2) != "no") }
      END { flush() }' "$f"
  done
  cat /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null |
    awk -v s="$suite" '$1 == "deb" { i = 2; if ($i ~ /^\[/) while ($i !~ /\]$/) i++; if ($i ~ /^\[/ || $i ~ /\]$/) i++; if ($(i + 1) == s) { print $i; exit } }'
}

mirror=${DEBIAN_MIRROR:-$(detect_mirror | head -n 1)}
if [ -z "$mirror" ]; then
  echo "rootfs.sh: no '$suite' source in /etc/apt; set DEBIAN_MIRROR=URL" >&2
  exit 1
fi
if ! command -v mmdebstrap >/dev/null 2>&1; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends mmdebstrap >/dev/null
fi
mkdir -p "$(dirname "$out")"
tmp="$out.tmp"
echo "rootfs.sh: Debian $suite from $mirror -> $out"
# minbase + python3 (3.11 in bookworm) and python3-venv (ensurepip); no recommends, no docs, man pages
# or translations, no apt lists or caches; merged /usr without the usrmerge package (which pulls perl).
mmdebstrap --quiet --variant=minbase --include=python3,python3-venv \
  --hook-dir=/usr/share/mmdebstrap/hooks/merged-usr \
  --aptopt='APT::Install-Recommends "false"' \
  --dpkgopt='path-exclude=/usr/share/doc/*' \
  --dpkgopt='path-exclude=/usr/share/man/*' \
  --dpkgopt='path-exclude=/usr/share/locale/*' \
  --dpkgopt='path-include=/usr/share/locale/locale.alias' \
  --customize-hook='rm -rf "$1"/var/lib/apt/lists/* "$1"/var/cache/apt/*' \
  --format=tar "$suite" "$tmp" "$mirror"
mv "$tmp" "$out"
