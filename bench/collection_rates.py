#!/usr/bin/python3
"""Rates of the at-scale collections, per task, round and proposer, from the committed shards.

Reads data/<task>/collection/{shard,bR-shard}-i-of-N.{json,h5} (what scripts/collect-at-scale.sh
commits for each finished shard) and prints, per collection family (round 0: uniform starts;
round R: the mixture uniform:0.3,dm:0.7 with the dm trained on the rounds before) and, within a
bootstrapped round, per proposer (the same conditions; where a shard holds every proposer's
guesses, interleaved in time, so the same machine load; where some shards hold one proposer's
only, as two_car:b1's, also over the shards that hold every proposer's, the like-for-like rows):
  attempts, verified, solver core-hours (the sum of the solves' times; shards ran at nice 19 on
  a machine also used for development, so rates are lower bounds), verified per core-hour,
  optima kept (verified, J <= the task's threshold, de-duplicated per condition) and kept per
  core-hour, and optima kept per condition (over the conditions with one at least).
Usage: /usr/bin/python3 bench/collection_rates.py [TASK ...]   (default: every task with shards)
"""
import atexit
import glob
import json
import os
import re
import subprocess
import sys
import tempfile

import h5py


def shards(task):
    """{family: [(json, h5), ...]} of the committed shards of TASK."""
    out = {}
    for j in sorted(glob.glob(f"data/{task}/collection/*shard-*-of-*.json")):
        m = re.match(r"(?:(b\d+)-)?shard-\d+-of-\d+\.json$", os.path.basename(j))
        if not m:
            continue
        out.setdefault(m.group(1) or "b0", []).append((j, optima(j[:-5] + ".h5")))
    return out


def optima(h):
    """The shard's optima file: H, or, once the .h5 files of a complete collection have left the
    tree (data/README.md), its version in git history, copied to a temporary file."""
    if os.path.exists(h):
        return h
    rev = subprocess.run(["git", "rev-list", "-1", "HEAD", "--", h], capture_output=True,
                         text=True).stdout.strip()  # the commit that took it out
    blob = subprocess.run(["git", "show", f"{rev}^:{h}"], capture_output=True) if rev else None
    if not blob or blob.returncode != 0:
        sys.exit(f"collection_rates: {h} is neither in the tree nor in git history "
                 "(a shallow clone?); its .json alone does not give the optima kept per proposer")
    tmp = tempfile.NamedTemporaryFile(suffix=".h5", delete=False)
    tmp.write(blob.stdout)
    tmp.close()
    atexit.register(os.unlink, tmp.name)
    return tmp.name


def row(label, attempts, verified, seconds, kept, conditions):
    ch = seconds / 3600.0
    rate = lambda n: f"{n / ch:.0f}" if ch > 0 else "-"
    per = f"{kept / conditions:.2f}" if conditions else "-"
    return (f"| {label} | {attempts} | {verified} | {ch:.2f} | {rate(verified)} | {kept} | "
            f"{rate(kept)} | {per} |")


def report(task):
    fams = shards(task)
    if not fams:
        return
    print(f"\n## {task}\n")
    print("| round (proposer) | attempts | verified | solver core-h | verified per core-h | "
          "optima kept | kept per core-h | kept per condition |")
    print("|---|---|---|---|---|---|---|---|")
    for fam in sorted(fams, key=lambda f: int(f[1:])):
        infos = [json.load(open(j)) for j, _ in fams[fam]]
        kept, cond_all = 0, set()
        names = None
        per_shard = []  # per shard: {proposer k: (optima kept, their conditions)}
        for (j, h), info in zip(fams[fam], infos):
            with h5py.File(h, "r") as f:
                a = f["attempts"]
                c = a["condition"][:]
                kept += len(c)
                cond_all.update(c.tolist())
                mine = {}
                if "proposer" in a and info.get("by_proposer"):
                    names = [p["generator"] for p in info["by_proposer"]]
                    p = a["proposer"][:]
                    for k in range(len(names)):
                        mine[k] = (int((p == k).sum()), set(c[p == k].tolist()))
                per_shard.append(mine)
        gen = infos[0].get("generator", "?")
        revs = sorted({i.get("git_revision", "?")[:7] for i in infos})
        label = f"{int(fam[1:])}: {gen}, {len(infos)} shards at {'/'.join(revs)}"
        print(row(label, sum(i["attempts"] for i in infos), sum(i["verified"] for i in infos),
                  sum(i["solver_time_s"] for i in infos), kept, len(cond_all)))
        if not names or len(names) < 2:
            continue

        def proposer_rows(which, suffix):
            for k, name in enumerate(names):
                ps = [next(p for p in infos[i]["by_proposer"] if p["generator"] == name)
                      for i in which]
                conds = set().union(*(per_shard[i][k][1] for i in which))
                print(row(f"{int(fam[1:])} ({name}{suffix})", sum(p["attempts"] for p in ps),
                          sum(p["verified"] for p in ps), sum(p["solver_time_s"] for p in ps),
                          sum(per_shard[i][k][0] for i in which), len(conds)))

        proposer_rows(range(len(infos)), "")
        # A family whose mixture gives each proposer a block of guess indices (two_car:b1) has
        # shards of one proposer only, run at other times and machine loads: the like-for-like
        # comparison is over the shards where every proposer has attempts.
        both = [i for i, info in enumerate(infos)
                if all(p["attempts"] > 0 for p in info["by_proposer"])]
        if 0 < len(both) < len(infos):
            idx = [int(re.search(r"shard-(\d+)-of", fams[fam][i][0]).group(1)) for i in both]
            proposer_rows(both, f"; the {len(both)} shards with every proposer, "
                                f"{min(idx)}-{max(idx)}")


def main():
    os.chdir(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))  # the repository
    tasks = sys.argv[1:] or sorted({p.split("/")[1] for p in glob.glob("data/*/collection")})
    print("# Collection rates (bench/collection_rates.py, from the committed shards)")
    for t in tasks:
        report(t)
    print("\nSolver core-hours are the sum of the solves' times at nice 19 beside development "
          "work: the rates are lower bounds, and rounds run at different revisions (the solver's "
          "speed changed between them) compare only roughly; within a bootstrapped round the "
          "proposers share conditions, and their shards' machine load where a shard holds "
          "every proposer's guesses (the like-for-like rows where some shards do not). A proposer's 'kept' counts the "
          "optima it found first in its shard (de-duplication keeps one of each).")


if __name__ == "__main__":
    main()
