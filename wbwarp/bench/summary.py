"""Issue 12's and issue 21's tables of GPU figures, read off one ``wbwarp bench`` report."""

from __future__ import annotations

from typing import Any

GOALS = {
    "fit_1024x100_s": ("1024 particles x 100 iterations fit, end to end (s)", "<= 1.0"),
    "landscape_s": ("L0 x b landscape, 75 laps, nx 4450 (s)", "<= 15 (1e6 members)"),
    "large_domain_bound_fraction": ("large domains, fraction of the copy-bandwidth bound", ">= 0.60"),
    "small_batch_ratio": ("(10, 1, 4450) per member-step vs (1000, 1, 4450)", "<= 2"),
    "peer_speedup": ("wbwarp vs PyTorch (roll + scatter_add), same shape, same run", ">= 15x"),
}

GOALS21 = {
    "fit_workload_float32": ("fit workload (>= 1000, 1, 4450) float32 nearest, runs of 75 laps", ">= 300 G/s"),
    "fit_workload_float64": ("fit workload (>= 1000, 1, 4450) float64 nearest, runs of 75 laps", ">= 200 G/s"),
    "track_small_batch_ratio": ("small batch per member-step vs the fit workload, float64, track kernel", "<= 2"),
    "fit_workload_peer_speedup": ("fit workload vs PyTorch (roll + scatter_add), same shape, same run", ">= 15x"),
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


def _fit_runs(report: dict, dtype: str, kernel: str) -> list[dict]:
    """Timed fit-workload runs of one dtype and kernel, less any that did not give the global kernel's bits."""
    return [r for r in (report.get("fit_workload") or {}).get("runs", []) if r["dtype"] == dtype
            and r["kernel"] == kernel and r.get("same_bits_as_global") is not False]


def _best(runs: list[dict], members: int) -> dict | None:
    return max((r for r in runs if r["shape"][0] == members), key=lambda r: r["site_updates_per_s"], default=None)


def issue21_table(report: dict) -> dict[str, Any]:
    """Issue 21's figures: the fit workload on the track kernel (best block size) against the
    global kernel, the shared-memory bound, the small batch and the PyTorch peer."""
    out: dict[str, Any] = {}
    bounds = (report.get("fit_workload") or {}).get("shared_memory_bound", {})
    peers = []
    for dtype in ("float32", "float64"):
        runs = _fit_runs(report, dtype, "track")
        members = max((r["shape"][0] for r in runs), default=0)
        track, plain = _best(runs, members), _best(_fit_runs(report, dtype, "global"), members)
        entry = None
        if track:
            entry = {"value": track["site_updates_per_s"], "shape": track["shape"], "block_dim": track["block_dim"],
                     "global_site_updates_per_s": plain["site_updates_per_s"] if plain else None}
            bound = bounds.get(dtype)
            if bound:
                entry |= {"bound_site_updates_per_s": bound["site_updates_per_s"],
                          "bound_fraction": track["site_updates_per_s"] / bound["site_updates_per_s"],
                          "bound_derivation": bound["derivation"]}
            torch = [p for p in report.get("peer") or [] if "skipped" not in p and p["dtype"] == dtype
                     and p["shape"] == track["shape"]]
            if torch:
                peers.append({"shape": track["shape"], "dtype": dtype, "value": entry["value"] / torch[0]["site_updates_per_s"],
                              "torch_site_updates_per_s": torch[0]["site_updates_per_s"],
                              "wbwarp_site_updates_per_s": entry["value"]})
        out[f"fit_workload_{dtype}"] = entry
    runs = _fit_runs(report, "float64", "track")
    sizes = sorted({r["shape"][0] for r in runs})
    small, big = (_best(runs, sizes[0]), _best(runs, sizes[-1])) if len(sizes) > 1 else (None, None)
    out["track_small_batch_ratio"] = {"value": big["site_updates_per_s"] / small["site_updates_per_s"],
                                      "shapes": [small["shape"], big["shape"]]} if small and big else None
    out["fit_workload_peer_speedup"] = (min(peers, key=lambda p: p["value"]) | {"all": peers}) if peers else None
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
    if key.startswith("fit_workload_float"):
        text = f"{v / 1e9:.3g} G/s, track kernel, block {entry['block_dim']}, {tuple(entry['shape'])}"
        if entry.get("global_site_updates_per_s"):
            text += f" (global kernel {entry['global_site_updates_per_s'] / 1e9:.3g} G/s)"
        if entry.get("bound_fraction") is not None:
            text += (f"; {100 * entry['bound_fraction']:.0f} % of the shared-memory bound "
                     f"{entry['bound_site_updates_per_s'] / 1e9:.0f} G/s")
        return text
    if key == "track_small_batch_ratio":
        return f"{v:.2f}x ({tuple(entry['shapes'][0])} vs {tuple(entry['shapes'][1])})"
    if key in ("peer_speedup", "fit_workload_peer_speedup"):
        return f"{v:.1f}x (torch {entry['torch_site_updates_per_s'] / 1e9:.2f} G/s on {tuple(entry['shape'])} {entry['dtype']})"
    return f"{v:.2f}x"


def format_table(table: dict[str, Any], goals: dict[str, tuple[str, str]] = GOALS) -> str:
    """The table as Markdown: figure, measured, goal (``goals``: :data:`GOALS` or :data:`GOALS21`)."""
    lines = ["| figure | measured | goal |", "|---|---|---|"]
    for key, (label, goal) in goals.items():
        lines.append(f"| {label} | {_value(key, table.get(key))} | {goal} |")
    return "\n".join(lines)
