#!/usr/bin/env python3
"""Copies the Headline table of bench/results/default/report.md into README.md, between the
markers <!-- HEADLINE:BEGIN ... --> and <!-- HEADLINE:END -->, with the report's revision and
machine line. Run after refreshing bench/results/default/ (bench/results/README.md).
  Usage: scripts/readme-headline.py [REPORT.md] [README.md]"""
import re
import sys

report = sys.argv[1] if len(sys.argv) > 1 else "bench/results/default/report.md"
readme = sys.argv[2] if len(sys.argv) > 2 else "README.md"
text = open(report).read()
m = re.search(r"^## Headline\n\n(.*?)\n\n(\|.*?)\n\n", text, re.S | re.M)
if not m:
    sys.exit(f"{report}: no '## Headline' section with a table")
table = m.group(2)
rev = re.search(r"\(revision ([0-9a-f]+(?:-dirty)?)\)", text)
cells = re.search(r"Cells computed at revision ([^,]+), seeds ([0-9]+(?:\.\.[0-9]+)?)", text)
machine = re.search(r"^- \*\*Machine\*\*: (.*)$", text, re.M)
if rev is None or cells is None or machine is None:
    sys.exit(f"{report}: missing the revision, cell revision or machine line")
if "dirty" in rev.group(1) or "dirty" in cells.group(1):
    sys.exit(f"{report}: written or computed at a dirty revision; not copied")
block = (
    f"<!-- HEADLINE:BEGIN (filled from {report}, section Headline, by scripts/readme-headline.py) -->\n"
    f"{table}\n\n"
    f"Cells computed at revision {cells.group(1)}, seeds {cells.group(2)}; "
    f"{machine.group(1).rstrip('.')}.\n"
    "<!-- HEADLINE:END -->")
src = open(readme).read()
new, n = re.subn(r"<!-- HEADLINE:BEGIN.*?<!-- HEADLINE:END -->", lambda _: block, src, flags=re.S)
if n != 1:
    sys.exit(f"{readme}: expected one HEADLINE:BEGIN/END marker pair, found {n}")
open(readme, "w").write(new)
print(f"{readme}: headline from {report} (revision {rev.group(1)})")
