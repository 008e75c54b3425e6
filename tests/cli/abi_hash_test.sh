#!/usr/bin/env bash
# The plugin ABI guard's header hash (cmake/AbiHash.cmake): the build's abi_hash.hpp is the hash
# of every library's public headers (core, dataset, experiment, learn, cr3bp), a declaration
# changed in any of them changes it, a comment changed does not.
# Arguments: BUILD_DIR SOURCE_DIR
set -uo pipefail
build=$1 src=$2
work=$(mktemp -d /tmp/ds_abi_hash_XXXXXX)
trap 'rm -rf "$work"' EXIT
source "$(dirname "$0")/lib.sh"
libs="core dataset experiment learn cr3bp"
for l in $libs; do mkdir -p "$work/src/$l" && cp -r "$src/$l/include" "$work/src/$l/"; done
hash_of() {  # the hash AbiHash.cmake writes for the copies
  local dirs="" l
  for l in $libs; do dirs="$dirs${dirs:+|}$work/src/$l/include"; done
  rm -f "$work/h.hpp"
  cmake "-DHEADERS=$dirs" "-DOUT=$work/h.hpp" -P "$src/cmake/AbiHash.cmake" > /dev/null &&
    sed -n 's/.*DS_PUBLIC_HEADERS_SHA256 "\(.*\)".*/\1/p' "$work/h.hpp"
}
base=$(hash_of)
[ ${#base} = 64 ] && ok "hash of the public headers" || bad "no hash ($base)"
built=$(sed -n 's/.*DS_PUBLIC_HEADERS_SHA256 "\(.*\)".*/\1/p' "$build/generated/include/diffusolve/abi_hash.hpp")
[ "$built" = "$base" ] && ok "the build hashes every library's public headers" ||
  bad "the build's hash $built is not the hash of core, dataset, experiment, learn and cr3bp's headers ($base)"
for h in core/include/diffusolve/task.hpp dataset/include/diffusolve/dataset.hpp \
  experiment/include/diffusolve/experiment/records.hpp learn/include/diffusolve/learn/torch_loader.hpp \
  cr3bp/include/cr3bp/cr3bp.hpp; do
  f=$work/src/$h
  cp "$f" "$f.orig"
  echo "// a comment only" >> "$f"
  [ "$(hash_of)" = "$base" ] && ok "$h: a comment keeps the hash" || bad "$h: a comment changed the hash"
  echo "namespace ds_abi_test { int changed(); }" >> "$f"
  [ "$(hash_of)" != "$base" ] && ok "$h: a declaration changes the hash" || bad "$h: a declaration kept the hash"
  mv "$f.orig" "$f"
done
exit $fail
