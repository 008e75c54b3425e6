#!/usr/bin/env bash
# Benchmark: the warm-start curve. For a task and each solver profile, starts at verified optima
# perturbed by sigma = 0, 0.1%, 1%, 5%, 20% of each variable's range (generator `perturbed`), and
# uniform starts: success ratio, median iterations, median solve time, and how often the solve
# returns to the optimum it started from. Prints a table (and writes it as CSV to $OUT/curve.csv).
#   TASK (two_car)  SAMPLES per cell (100)  CONDITIONS (20)  REF_SAMPLES (200)  JOBS (cores)
#   PROFILES ("ipopt:lbfgs-cold ipopt:lbfgs-warm ipopt:exact-cold ipopt:exact-warm slsqp:cold slsqp:warm";
#   also slsqp:newton, ipopt:newton: newton=first before the warm profile; ipopt:prox: exact-warm
#   with hessian_prox=100)
#   SIGMAS ("0 0.001 0.01 0.05 0.2 uniform")  OUT (a temporary directory)  BUILD_DIR (build)
#   EXTRA ("": more dsrun flags for every cell, e.g. "--solver-opt tol=1e-5" for cr3bp)
#   A reference run can be reused: put its records.jsonl at $OUT/ref/records.jsonl.
set -euo pipefail
cd "$(dirname "$0")/.."
build=$(cd "${BUILD_DIR:-build}" && pwd)
task=${TASK:-two_car}
samples=${SAMPLES:-100}
conds=${CONDITIONS:-20}
ref_samples=${REF_SAMPLES:-200}
jobs=${JOBS:-$(nproc)}
profiles=${PROFILES:-"ipopt:lbfgs-cold ipopt:lbfgs-warm ipopt:exact-cold ipopt:exact-warm slsqp:cold slsqp:warm"}
sigmas=${SIGMAS:-"0 0.001 0.01 0.05 0.2 uniform"}
out=${OUT:-$(mktemp -d /tmp/ds_warm_XXXXXX)}
mkdir -p "$out"
dsrun="$build/dsrun"
echo "warm-start curve: task $task, $conds conditions, $samples starts per cell, git $(git rev-parse --short HEAD 2>/dev/null || echo unknown)"
source bench/lib.sh
machine_line
# Reference optima: multi-start from uniform guesses on the same protocol conditions.
if [ ! -s "$out/ref/records.jsonl" ]; then
  "$dsrun" --task "$task" --solver "${REF_SOLVER:-slsqp}" --samples "$ref_samples" --conditions "$conds" \
    --seed 1001 --jobs "$jobs" -q --out "$out/ref"
fi
solver_opts() {  # profile name -> dsrun flags
  case "$1" in
    ipopt:lbfgs-cold) echo "--solver ipopt --solver-opt profile=cold" ;;
    ipopt:lbfgs-warm) echo "--solver ipopt --solver-opt profile=warm" ;;
    ipopt:exact-cold) echo "--solver ipopt --solver-opt hessian_approximation=exact --solver-opt profile=cold" ;;
    ipopt:exact-warm) echo "--solver ipopt --solver-opt hessian_approximation=exact --solver-opt profile=warm" ;;
    slsqp:cold) echo "--solver slsqp --solver-opt profile=cold" ;;
    slsqp:warm) echo "--solver slsqp --solver-opt profile=warm" ;;
    # The Newton polish first (diffusolve/newton.hpp), the warm profile where it hands over.
    slsqp:newton) echo "--solver slsqp --solver-opt profile=warm --solver-opt newton=first" ;;
    ipopt:prox) echo "--solver ipopt --solver-opt hessian_approximation=exact --solver-opt profile=warm --solver-opt hessian_prox=100" ;;
    ipopt:newton) echo "--solver ipopt --solver-opt hessian_approximation=exact --solver-opt profile=warm --solver-opt newton=first" ;;
    *) echo "unknown profile $1" >&2; exit 2 ;;
  esac
}
for p in $profiles; do
  for s in $sigmas; do
    cell="$out/${p/:/_}_$s"
    [ -s "$cell/summary.json" ] && continue
    if [ "$s" = uniform ]; then gen="--generator uniform"; else
      gen="--generator perturbed --generator-opt reference=$out/ref/records.jsonl --generator-opt sigma=$s"; fi
    # shellcheck disable=SC2046
    "$dsrun" --task "$task" $gen $(solver_opts "$p") --samples "$samples" --conditions "$conds" \
      --seed 7 --jobs "$jobs" --time-limit 60 ${EXTRA:-} -q --out "$cell"
  done
done
python3 - "$out" "$task" "$profiles" "$sigmas" <<'PY'
import json, os, sys
out, task, profiles, sigmas = sys.argv[1], sys.argv[2], sys.argv[3].split(), sys.argv[4].split()
ref = {}
for line in open(os.path.join(out, "ref", "records.jsonl")):
    r = json.loads(line)
    if r["success"]:
        ref.setdefault(r["condition"], []).append((r["x"], r["objective"]))
def median(v):
    v = sorted(v)
    return v[len(v) // 2] if v else float("nan")
rows = []
print("%-18s %8s %8s %10s %12s %10s" % ("profile", "sigma", "success", "iters_med", "time_med_s", "same_opt"))
for p in profiles:
    base = None
    for s in sigmas:
        cell = os.path.join(out, p.replace(":", "_") + "_" + s)
        recs = [json.loads(l) for l in open(os.path.join(cell, "records.jsonl"))]
        ok = [r for r in recs if r["success"]]
        # Same optimum: the objective of the reference optimum nearest to the start, to 1e-4
        # relative (two_car's optima are not isolated in x: many control sequences give one t_f).
        same = 0
        if s != "uniform":
            for r in ok:
                cands = ref.get(r["condition"], [])
                if not cands:
                    continue
                start = min(cands, key=lambda c: sum((a - b) ** 2 for a, b in zip(c[0], r["x0"])))
                if abs(start[1] - r["objective"]) <= 1e-4 * max(1.0, abs(start[1])):
                    same += 1
        row = {"profile": p, "sigma": s, "starts": len(recs), "success": len(ok) / max(1, len(recs)),
               "iterations_median": median([r["iterations"] for r in ok]),
               "solve_time_median_s": median([r["solve_time_s"] for r in ok]),
               "same_optimum": (same / len(ok)) if ok and s != "uniform" else float("nan")}
        rows.append(row)
        print("%-18s %8s %8.3f %10.1f %12.4f %10.3f" % (p, s, row["success"], row["iterations_median"],
              row["solve_time_median_s"], row["same_optimum"]))
    uni = [r for r in rows if r["profile"] == p and r["sigma"] == "uniform"]
    one = [r for r in rows if r["profile"] == p and r["sigma"] == "0.01"]
    if uni and one and one[0]["iterations_median"] > 0 and one[0]["solve_time_median_s"] > 0:
        print("%-18s   sigma 1%% vs uniform: %.1fx fewer iterations, %.1fx less time" % (p,
              uni[0]["iterations_median"] / one[0]["iterations_median"],
              uni[0]["solve_time_median_s"] / one[0]["solve_time_median_s"]))
with open(os.path.join(out, "curve.csv"), "w") as f:
    f.write("profile,sigma,starts,success,iterations_median,solve_time_median_s,same_optimum\n")
    for r in rows:
        f.write("%s,%s,%d,%.4f,%.1f,%.5f,%.4f\n" % (r["profile"], r["sigma"], r["starts"], r["success"],
                r["iterations_median"], r["solve_time_median_s"], r["same_optimum"]))
print("csv:", os.path.join(out, "curve.csv"))
PY
