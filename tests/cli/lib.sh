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
# journal_grew JOURNAL...: true once one of the attempt journals holds a record: its size has
# passed the one it had when first seen non-empty (its header, written in one write when the
# journal is created). The sizes seen are kept in journal_header (declare -A journal_header, and
# empty it, before each run watched). The interruption tests signal once this holds, so that the
# run has recorded something and still has work to do when the signal lands.
journal_grew() {
  local f s
  for f in "$@"; do
    [ -f "$f" ] || continue
    s=$(stat -c %s "$f" 2> /dev/null) || continue
    [ "$s" -gt 0 ] || continue
    [ -n "${journal_header[$f]:-}" ] || journal_header[$f]=$s
    [ "$s" -gt "${journal_header[$f]}" ] && return 0
  done
  return 1
}
# kill_resume_loop ROUNDS STOP PAUSE PROBE OUTPUT PROGRESS -- CMD...: the kill -9 and resume loop.
# Up to ROUNDS times, until the command STOP succeeds: start CMD in the background (stderr
# dropped), run PAUSE ROUND PID (it sleeps or waits: the moment of the kill), kill -9 CMD, reap
# it, then run PROBE, which prints the progress so far (a count) and fails when the output is
# unreadable. Calls bad when PROBE fails ("unreadable OUTPUT after kill N") or the count goes
# back ("kill N: PROGRESS went back from A to B"). Leaves kills (the kills that landed), before
# (the last count) and counts (" A->B" for each kill) for the test's own checks.
kill_resume_loop() {
  local rounds=$1 stop=$2 pause=$3 probe=$4 output=$5 progress=$6 i pid after
  shift 7
  kills=0 before=0 counts=""
  for i in $(seq 1 "$rounds"); do
    "$stop" && break
    "$@" 2> /dev/null &
    pid=$!
    "$pause" "$i" "$pid"
    kill -9 "$pid" 2> /dev/null && kills=$((kills + 1))
    wait "$pid" 2> /dev/null
    after=$("$probe") || { bad "unreadable $output after kill $i"; after=-1; }
    [ "$after" -ge "$before" ] || bad "kill $i: $progress went back from $before to $after"
    counts="$counts $before->$after"
    before=$after
  done
}
