"""Issue 12's table of GPU figures, read off one ``wbwarp bench`` report."""

from __future__ import annotations

from typing import Any

GOALS = {
    "fit_1024x100_s": ("1024 particles x 100 iterations fit, end to end (s)", "<= 1.0"),
    "landscape_s": ("L0 x b landscape, 75 laps, nx 4450 (s)", "<= 15 (1e6 members)"),
    "large_domain_bound_fraction": ("large domains, fraction of the copy-bandwidth bound", ">= 0.60"),
    "small_batch_ratio": ("(10, 1, 4450) per member-step vs (1000, 1, 4450)", "<= 2"),
    "peer_speedup": ("wbwarp vs PyTorch (roll + scatter_add), same shape, same run", ">= 15x"),
}


def _rate(report: dict, shape: tuple[int, int, int], dtype: str) -> float | None:
    rows = [r for r in report["steps"] if tuple(r["shape"]) == shape and r["dtype"] == dtype
            and r["scheme"] == "cellbedform" and r["landing"] == "nearest"]
    return max((r["site_updates_per_s"] for r in rows), default=None)


def issue12_table(report: dict) -> dict[str, Any]:
    """Each figure of the issue's table from the bench report (None where not measured)."""
    out: dict[str, Any] = {}
    fit = [f for f in report["fits"] if f["particles"] == 1024 and f["iters"] == 100 and f.get("spectra") != "host"]
    out["fit_1024x100_s"] = {"value": fit[0]["wall_s"], "share": fit[0]["share"]} if fit else None
    ls = report.get("landscape")
    out["landscape_s"] = {"value": ls["wall_s"], "members": ls["members"], "share": ls["share"]} if ls else None
    large = [r for r in report["steps"] if r["shape"][1] * r["shape"][2] >= 4096 * 4096 and r["bound_fraction"]]
    best = max(large, key=lambda r: r["bound_fraction"], default=None)
    out["large_domain_bound_fraction"] = None if best is None else {
        "value": best["bound_fraction"], "shape": best["shape"], "dtype": best["dtype"], "landing": best["landing"],
        "site_updates_per_s": best["site_updates_per_s"]}
    small, big = _rate(report, (10, 1, 4450), "float64"), _rate(report, (1000, 1, 4450), "float64")
    out["small_batch_ratio"] = {"value": big / small, "dtype": "float64"} if small and big else None
    peers = []
    for p in report.get("peer") or []:
        if "skipped" in p:
            continue
        ours = _rate(report, tuple(p["shape"]), p["dtype"])
        if ours:
            peers.append({"shape": p["shape"], "dtype": p["dtype"], "torch_site_updates_per_s": p["site_updates_per_s"],
                          "wbwarp_site_updates_per_s": ours, "value": ours / p["site_updates_per_s"]})
    skipped = [p["skipped"] for p in report.get("peer") or [] if "skipped" in p]
    out["peer_speedup"] = (min(peers, key=lambda p: p["value"]) | {"all": peers}) if peers else (
        {"value": None, "note": skipped[0]} if skipped else None)
    return out


def _value(key: str, entry: dict | None) -> str:
    if entry is None or entry.get("value") is None:
        return "not measured" + (f" ({entry['note']})" if entry and entry.get("note") else "")
    v = entry["value"]
    if key == "large_domain_bound_fraction":
        return f"{100 * v:.1f} % ({entry['site_updates_per_s'] / 1e9:.0f} G/s, {tuple(entry['shape'])} {entry['dtype']})"
    if key == "fit_1024x100_s" or key == "landscape_s":
        share = ", ".join(f"{k} {100 * s:.0f}%" for k, s in entry["share"].items())
        extra = f"{entry['members']} members; " if key == "landscape_s" else ""
        return f"{v:.2f} s ({extra}{share})"
    if key == "peer_speedup":
        return f"{v:.1f}x (torch {entry['torch_site_updates_per_s'] / 1e9:.2f} G/s on {tuple(entry['shape'])} {entry['dtype']})"
    return f"{v:.2f}x"


def format_table(table: dict[str, Any]) -> str:
    """The table as Markdown: figure, measured, goal."""
    lines = ["| figure | measured | goal |", "|---|---|---|"]
    for key, (label, goal) in GOALS.items():
        lines.append(f"| {label} | {_value(key, table.get(key))} | {goal} |")
    return "\n".join(lines)
