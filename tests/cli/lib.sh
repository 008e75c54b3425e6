# Helpers shared by the CLI test scripts (source it after setting $work, a scratch directory).
#   ok MSG / bad MSG: report (bad sets fail=1)
#   expect CODE PATTERN -- command...: exit code CODE and a message matching PATTERN on stderr,
#   and no crash (terminate, segfault, core dump).
fail=0
ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; fail=1; }
expect() {
  local code=$1 pattern=$2
  shift 3
  "$@" > "$work/out" 2> "$work/err"
  local rc=$?
  if [ "$rc" -ne "$code" ]; then bad "exit $rc (wanted $code): $*"; cat "$work/err"; return; fi
  if ! grep -qE -- "$pattern" "$work/err"; then bad "message /$pattern/ missing: $*"; cat "$work/err"; return; fi
  if grep -qiE "terminate called|Segmentation|core dumped" "$work/err"; then bad "crash: $*"; return; fi
  ok "$* -> $code"
}
