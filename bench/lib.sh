# Shared by the bench scripts (source it): the machine line every benchmark prints first, and
# bench_setup, which every script runs first: build (BUILD, default build), out (OUT, default
# bench/results), rev (the revision, -dirty when not clean) and machine.
bench_setup() {
  build=${BUILD:-build}
  out=${OUT:-bench/results}
  rev=$(revision)
  machine=$(machine_line)
}
machine_line() {
  echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), git $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
}
# The short revision of the work tree, with -dirty when anything but bench/results differs from
# HEAD (figures written then do not come from a clean revision).
revision() {
  echo "$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!bench/results' || echo -dirty)"
}
