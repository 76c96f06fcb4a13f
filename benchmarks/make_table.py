"""Print the markdown step table of a ``wbwarp bench`` JSON (for docs/benchmarks.md)."""

from __future__ import annotations

import json
import sys

report = json.load(open(sys.argv[1]))
print("| shape (M, ny, nx) | dtype | landing | site-updates/s | GB/s at 16/24 B | of bound |")
print("|---|---|---|---|---|---|")
for r in report["steps"]:
    if r["scheme"] == "cellbedform":
        print(f"| {tuple(r['shape'])} | {r['dtype']} | {r['landing']} | {r['site_updates_per_s'] / 1e9:.2f} G "
              f"| {r['achieved_GBps']:.0f} | {100 * r['bound_fraction']:.1f} % |")
