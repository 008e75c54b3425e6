# Shared by the bench scripts (source it): the machine line every benchmark prints first.
machine_line() {
  echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), git $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
}
# The short revision of the work tree, with -dirty when anything but bench/results differs from
# HEAD (figures written then do not come from a clean revision).
revision() {
  echo "$(git rev-parse --short HEAD)$(git diff --quiet HEAD -- . ':!bench/results' || echo -dirty)"
}
