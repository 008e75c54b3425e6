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
# wait_for PID LIMIT CMD...: wait until CMD succeeds (checked every 0.1 s), PID has exited, or
# LIMIT seconds have passed, whichever comes first. The kill -9 loops use it to kill at a moment
# defined by progress rather than by the clock (the sanitizer builds run 4-10x slower).
wait_for() {
  local pid=$1 end=$((SECONDS + $2))
  shift 2
  while kill -0 "$pid" 2> /dev/null && [ "$SECONDS" -lt "$end" ] && ! "$@"; do sleep 0.1; done
}
