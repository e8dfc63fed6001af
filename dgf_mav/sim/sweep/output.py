"""The sweep's table (CSV for spreadsheets, JSON for scripts) and the Fig. 5 style plot."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dgf_mav.record import write_json

LABELS = {"game.decision_distance": "decision distance D (m)", "swarm.count": "N"}
SHORT = {"game.decision_distance": "D", "swarm.count": "n"}


def short(key: str) -> str:
    return SHORT.get(key, key)


def _flat(row: dict[str, Any]) -> dict[str, Any]:
    """Nested metrics (``per_hole``) become ``per_hole.A`` columns; lists become JSON text."""
    out: dict[str, Any] = {}
    for key, value in row.items():
        if isinstance(value, dict):
            for k, v in _flat(value).items():
                out[f"{key}.{k}"] = v
        elif isinstance(value, (list, tuple)):
            out[key] = json.dumps(value)
        else:
            out[key] = value
    return out


def columns(rows: list[dict[str, Any]], axes: list[str]) -> list[str]:
    """Grid parameters first, then seed, then every metric seen in any row, error last."""
    seen: dict[str, None] = {}
    for row in rows:
        seen.update(dict.fromkeys(_flat(row)))
    first = [*axes, "seed"]
    rest = [c for c in seen if c not in first and c != "error"]
    return [*first, *rest, "error"]


def write_table(rows: list[dict[str, Any]], axes: list[str], out: Path) -> tuple[Path, Path]:
    cols = columns(rows, axes)
    csv_path = out / "sweep.csv"
    tmp = csv_path.with_suffix(".csv.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            flat = _flat(row)
            writer.writerow({c: ("" if flat.get(c) is None else flat.get(c)) for c in cols})
    tmp.replace(csv_path)
    json_path = out / "sweep.json"
    write_json(json_path, {"axes": axes, "rows": rows})
    return csv_path, json_path


def _passage(row: dict[str, Any]) -> float:
    value = row.get("passage_time_s")
    if row.get("error") or not isinstance(value, (int, float)) or not math.isfinite(value):
        return math.nan
    return float(value)


def summarise(rows: list[dict[str, Any]], x_key: str, family: list[str]) -> dict[tuple, dict[str, np.ndarray]]:
    """Per family (the other grid values) and x: mean/min/max/std passage time over seeds."""
    groups: dict[tuple, dict[Any, list[float]]] = {}
    for row in rows:
        fam = tuple(row.get(k) for k in family)
        groups.setdefault(fam, {}).setdefault(row.get(x_key), []).append(_passage(row))
    out = {}
    for fam, by_x in groups.items():
        xs = sorted(by_x)
        vals = [np.array(by_x[x]) for x in xs]
        ok = [v[np.isfinite(v)] for v in vals]
        out[fam] = {
            "x": np.array(xs, dtype=float),
            "mean": np.array([v.mean() if v.size else np.nan for v in ok]),
            "std": np.array([v.std() if v.size else np.nan for v in ok]),
            "min": np.array([v.min() if v.size else np.nan for v in ok]),
            "max": np.array([v.max() if v.size else np.nan for v in ok]),
            "runs": np.array([v.size for v in vals]),
            "through": np.array([o.size for o in ok]),
        }
    return out


def plot_passage(rows: list[dict[str, Any]], axes: dict[str, list[Any]], title: str, path: Path) -> Path:
    """Passage time against the swept parameter, mean with the min-max band over seeds."""
    swept = [k for k, v in axes.items() if len(v) > 1]
    x_key = "game.decision_distance" if "game.decision_distance" in swept else (swept[0] if swept else
                                                                               next(iter(axes), "seed"))
    family = [k for k in axes if k != x_key]
    stats = summarise(rows, x_key, family)
    fig = Figure(figsize=(8.0, 6.0), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    ax, ax_ok = fig.subplots(2, 1, sharex=True, height_ratios=[3, 1])
    for k, (fam, s) in enumerate(sorted(stats.items(), key=lambda kv: tuple(str(v) for v in kv[0]))):
        label = ", ".join(f"{short(key)}={val}" for key, val in zip(family, fam)) or "all runs"
        colour = f"C{k % 10}"
        ax.plot(s["x"], s["mean"], marker="o", color=colour, label=f"{label} (mean)")
        ax.fill_between(s["x"], s["min"], s["max"], color=colour, alpha=0.2, lw=0)
        ax.errorbar(s["x"], s["mean"], yerr=s["std"], fmt="none", ecolor=colour, capsize=3, lw=0.8)
        ax_ok.plot(s["x"], 100.0 * s["through"] / np.maximum(s["runs"], 1), marker="s", color=colour)
    seeds = sorted({r.get("seed") for r in rows})
    ax.set_title(f"{title}\npassage time vs {LABELS.get(x_key, x_key)} (Fig. 5): mean ± std, band min-max over "
                 f"{len(seeds)} seed(s)", fontsize=10)
    ax.set_ylabel("passage time (s)")
    ax.grid(alpha=0.3)
    if stats:
        ax.legend(fontsize=8)
    ax_ok.set_ylabel("all through (%)")
    ax_ok.set_ylim(-5, 105)
    ax_ok.grid(alpha=0.3)
    ax_ok.set_xlabel(LABELS.get(x_key, x_key))
    fig.savefig(path, dpi=110)
    return path
