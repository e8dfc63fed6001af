"""One function per figure; each takes a :class:`View` and returns a matplotlib Figure.

They follow the paper's figures so a reader can hold ours next to theirs: trajectories and
snapshots (Figs. 3/4/10), speed components (Fig. 6), control-term magnitudes (Fig. 7),
distances to one UAV and the minimum pair distance against d and d − δ (Figs. 8/9), plus a
hole timeline the paper only describes in words (who held the passage right when).
"""
from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from dgf_mav.analysis.report.data import DELTA, STATE_NAMES, View, distances_from, headline, nearest_distances
from dgf_mav.analysis.report.style import STATE_COLOURS, draw_mission, hole_colour, map_extent, map_limits, vehicle_colours

DPI = 110


def _figure(size: tuple[float, float], view: View, subtitle: str) -> Figure:
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    fig.suptitle(f"{_wrap(headline(view.record), size[0])}\n{subtitle}", fontsize=10)
    return fig


def _wrap(text: str, width_in: float) -> str:
    """Break the headline at its separators so a narrow figure need not be widened for it."""
    limit = max(30, int(width_in * 13))
    lines, line = [], ""
    for part in text.split("  ·  "):
        joined = f"{line}  ·  {part}" if line else part
        if line and len(joined) > limit:
            lines.append(line)
            line = part
        else:
            line = joined
    return "\n".join([*lines, line])


def map_figsize(view: View, *, long_side: float = 7.2, short_min: float = 3.6) -> tuple[float, float]:
    """A figure shaped like the flown area, so a tall map does not leave half the page white."""
    lo, hi = map_extent(view)
    north, east = float(hi[0] - lo[0]), float(hi[1] - lo[1])
    if north >= east:
        axes = (max(short_min, long_side * east / north), long_side)
    else:
        axes = (long_side * 1.3, max(short_min, long_side * 1.3 * north / east))
    return (max(axes[0] + 1.3, 5.2), axes[1] + 1.6)


def _lines(ax: Any, x: np.ndarray, ys: np.ndarray, colours: list[str], *, lw: float = 0.8) -> None:
    """Many time series in one artist: hundreds of UAVs draw as fast as one."""
    n = ys.shape[1]
    segs = [np.column_stack([x, ys[:, i]]) for i in range(n)]
    alpha = 0.9 if n <= 30 else max(0.15, 30.0 / n)
    ax.add_collection(LineCollection(segs, colors=colours, linewidths=lw, alpha=alpha))
    finite = ys[np.isfinite(ys)]
    if len(x) and finite.size:
        lo, hi = float(finite.min()), float(finite.max())
        pad = 0.05 * max(hi - lo, 1e-3)
        ax.set_xlim(float(x[0]), float(x[-1]) if x[-1] > x[0] else float(x[0]) + 1.0)
        ax.set_ylim(lo - pad, hi + pad)


def _subswarm_legend(ax: Any, view: View, **kw: Any) -> None:
    present = sorted(set(int(h) for h in view.final_hole))
    handles = [Line2D([], [], color=hole_colour(h), lw=2,
                      label=f"sub-swarm {view.hole_names[h]}" if 0 <= h < len(view.hole_names) else "unassigned")
               for h in present]
    if handles:
        ax.legend(handles=handles, fontsize=7, **kw)


def _state_legend(ax: Any, **kw: Any) -> None:
    handles = [Line2D([], [], ls="", marker="o", color=c, label=s) for s, c in zip(STATE_NAMES, STATE_COLOURS)]
    ax.legend(handles=handles, fontsize=7, **kw)


def trajectories(view: View) -> Figure:
    fig = _figure(map_figsize(view), view, "trajectories by sub-swarm (o start, ■ end)")
    ax = fig.add_subplot()
    draw_mission(ax, view.mission)
    colours = vehicle_colours(view.final_hole)
    segs = [np.column_stack([view.q[:, i, 1], view.q[:, i, 0]]) for i in range(view.n)]
    ax.add_collection(LineCollection(segs, colors=colours, linewidths=0.9, alpha=0.8 if view.n <= 50 else 0.35))
    if len(view.t):
        ax.scatter(view.q[0, :, 1], view.q[0, :, 0], s=14, facecolors="none", edgecolors=colours, zorder=6)
        ax.scatter(view.q[-1, :, 1], view.q[-1, :, 0], s=14, marker="s", c=colours, zorder=6)
    map_limits(ax, view)
    _subswarm_legend(ax, view, loc="lower right")
    return fig


def snapshot_moments(view: View) -> list[tuple[int, str]]:
    """Four different instants like Figs. 3a-d: the start, the game under way, the middle of
    the passage, the end; each with what it shows.

    The decision often happens at t = 0 (the swarm starts inside the decision distance), so
    when it is not clearly after the start the second panel shows the first passage right
    instead. Instants closer than a twentieth of the run are spread out, so no two panels repeat.
    """
    if not len(view.t):
        return []
    events = view.record.events

    def first(kinds: tuple[str, ...]) -> float | None:
        return next((float(e["t"]) for e in events if e.get("kind") in kinds and e.get("t") is not None), None)

    crosses = sorted(float(e["t"]) for e in events if e.get("kind") in ("cross", "pass") and e.get("t") is not None)
    t0, t1 = float(view.t[0]), float(view.t[-1])
    gap = (t1 - t0) / 20
    decision, grant = first(("decision",)), first(("grant",))
    if decision is not None and decision - t0 >= gap:
        second = (decision, "decision")
    elif grant is not None and t0 + gap <= grant <= t1 - 2 * gap:
        second = (grant, "first passage right")
    else:
        second = (t0 + (t1 - t0) / 3, "")
    third = (crosses[len(crosses) // 2], "half through") if crosses else (t0 + 2 * (t1 - t0) / 3, "")
    if third[0] - second[0] < gap or t1 - third[0] < gap:
        third = ((second[0] + t1) / 2, "")
    wanted = [(t0, "start"), second, third, (t1, "end")]
    rows = [int(np.argmin(np.abs(view.t - w))) for w, _ in wanted]
    if len(set(rows)) < len(rows):  # a very short record: spread evenly instead
        rows = sorted(set(np.linspace(0, len(view.t) - 1, 4).round().astype(int).tolist()))
        return [(r, "") for r in rows]
    return [(r, label) for r, (_, label) in zip(rows, wanted)]


def snapshot_rows(view: View) -> list[int]:
    return [row for row, _ in snapshot_moments(view)]


def snapshots(view: View, *, trail_s: float = 10.0) -> Figure:
    lo, hi = map_extent(view)
    tall = (hi[0] - lo[0]) > 1.3 * (hi[1] - lo[1])  # a tall map reads best as one row of four
    fig = _figure((14.0, 6.5) if tall else (12.0, 9.0), view, "snapshots: positions coloured by motion "
                  f"state, trails of the last {trail_s:g} s by sub-swarm")
    axes = fig.subplots(1, 4) if tall else fig.subplots(2, 2)
    moments = snapshot_moments(view)
    rows = [row for row, _ in moments]
    colours = vehicle_colours(view.final_hole)
    for ax, (row, label), letter in zip(axes.flat, moments, "abcd"):
        draw_mission(ax, view.mission, labels=False)
        t = view.t[row]
        first = int(np.searchsorted(view.t, t - trail_s))
        segs = [np.column_stack([view.q[first : row + 1, i, 1], view.q[first : row + 1, i, 0]]) for i in range(view.n)]
        ax.add_collection(LineCollection(segs, colors=colours, linewidths=0.7, alpha=0.6))
        st = np.clip(view.state[row].astype(int), 0, 4)
        ax.scatter(view.q[row, :, 1], view.q[row, :, 0], s=16 if view.n <= 60 else 6,
                   c=[STATE_COLOURS[s] for s in st], edgecolors="black", linewidths=0.3, zorder=6)
        map_limits(ax, view)
        ax.set_title(f"({letter}) t = {t:.1f} s" + (f", {label}" if label else ""), fontsize=9)
    if rows:
        _state_legend(axes.flat[0], loc="lower right")
    for ax in list(axes.flat)[len(rows):]:
        ax.set_axis_off()
    return fig


def speeds(view: View) -> Figure:
    fig = _figure((10.0, 8.0), view, "speed components per UAV (Fig. 6)")
    axes = fig.subplots(3, 1, sharex=True)
    colours = vehicle_colours(view.final_hole)
    speed = np.linalg.norm(view.p, axis=2)
    for ax, ys, label in zip(axes, (view.p[:, :, 0], view.p[:, :, 1], speed),
                             ("v north (m/s)", "v east (m/s)", "|v| (m/s)")):
        _lines(ax, view.t, ys, colours)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[2].axhline(view.mission.control.max_speed, color="black", ls=":", lw=1, label="max_speed")
    axes[2].legend(fontsize=7, loc="upper right")
    _subswarm_legend(axes[0], view, loc="upper right")
    axes[-1].set_xlabel(f"time (s)   [one control step = {view.mission.control.dt:g} s]")
    return fig


def controls(view: View) -> Figure:
    fig = _figure((10.0, 8.0), view, "control-term magnitudes per UAV (Fig. 7)")
    axes = fig.subplots(3, 1, sharex=True)
    colours = vehicle_colours(view.final_hole)
    rec = view.record
    for ax, name, label in zip(axes, ("u_alpha", "u_beta", "u_gamma"),
                               ("|uα| UAV-UAV (m/s²)", "|uβ| UAV-obstacle (m/s²)", "|uγ| target (m/s²)")):
        _lines(ax, view.t, np.asarray(getattr(rec, name), dtype=np.float64)[view.idx], colours)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    _subswarm_legend(axes[0], view, loc="upper right")
    axes[-1].set_xlabel("time (s)")
    return fig


def distances(view: View, *, uav: int | None = None) -> Figure:
    uav = view.n - 1 if uav is None else uav
    d, width = view.mission.flocking.d, view.mission.vehicle.width
    fig = _figure((10.0, 8.0), view, f"distances: UAV {uav + 1} to the others (Fig. 8), minimum distances (Fig. 9)")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    dist = distances_from(view.q, uav)
    others = [c for i, c in enumerate(vehicle_colours(view.final_hole)) if i != uav]
    if view.n > 1:
        _lines(ax1, view.t, np.delete(dist, uav, axis=1), others, lw=0.6)
    ax1.set_ylabel(f"distance to UAV {uav + 1} (m)")
    ax1.set_yscale("symlog", linthresh=10.0)
    ax2.plot(view.t, np.nanmin(dist, axis=1) if view.n > 1 else view.t * np.nan, lw=1.0, color="#1f77b4",
             label=f"UAV {uav + 1}: nearest neighbour")
    nearest = nearest_distances(view.q)
    with np.errstate(all="ignore"):
        swarm_min = np.nanmin(np.where(np.isfinite(nearest), nearest, np.inf), axis=1)
    ax2.plot(view.t, np.where(np.isfinite(swarm_min), swarm_min, np.nan), lw=1.0, color="black",
             label="whole swarm: min pair distance")
    for ax in (ax1, ax2):
        ax.axhline(d, color="#2ca02c", ls="--", lw=1, label=f"d = {d:g} m")
        ax.axhline(d - DELTA, color="#ff7f0e", ls="--", lw=1, label=f"d − δ = {d - DELTA:g} m")
        ax.axhline(width, color="#d62728", ls=":", lw=1, label=f"collision (R2 = {width:g} m)")
        ax.grid(alpha=0.3)
    ax2.set_ylabel("minimum distance (m)")
    ax2.set_ylim(0, max(2 * d, float(np.nanmax(swarm_min[np.isfinite(swarm_min)])) if np.isfinite(swarm_min).any()
                        else 2 * d) * 1.05)
    ax2.legend(fontsize=7, loc="upper right")
    ax2.set_xlabel("time (s)")
    return fig


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) index pairs of the True stretches of a 1-D mask, end exclusive."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[::2], edges[1::2]))


def _hole_occupancy(view: View) -> np.ndarray:
    """(T', H) UAVs inside each hole at each kept instant, judged from positions."""
    from dgf_mav.mission.scenario import scene_for

    scene = scene_for(view.mission)
    occ = np.zeros((len(view.t), len(scene.holes)), dtype=np.int64)
    for k in range(len(view.t)):
        inside = scene.in_hole(view.q[k])
        inside = inside[inside >= 0]
        if inside.size:
            occ[k] = np.bincount(inside, minlength=len(scene.holes))
    return occ


def holes(view: View) -> Figure:
    names = view.hole_names
    mode = getattr(getattr(view.mission, "game", None), "mode", None)
    fig = _figure((11.0, 8.5), view, f"hole timeline{f' ({mode})' if mode else ''}: passage rights (S3 until "
                  "through, two rows so overlaps show), green | grant, × crossing, red | two in a hole")
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True, height_ratios=[2, 1.3, 1.3])
    rec = view.record
    t_all = np.asarray(rec.t)
    state_all, hole_all, through_all = np.asarray(rec.state), np.asarray(rec.hole), np.asarray(rec.through)
    crossings = {(e.get("uav"), e.get("hole")): e["t"] for e in rec.events
                 if e.get("kind") in ("cross", "pass") and e.get("t") is not None}
    grants = [e for e in rec.events if e.get("kind") == "grant" and e.get("t") is not None]
    lanes = max(len(names), 1)
    occupancy = _hole_occupancy(view)
    for h, name in enumerate(names):
        order = [e["uav"] for e in grants if e.get("hole") == name]
        for i in range(view.n):
            # the passage right until the UAV is through; S3 kept past the wall is exit clearance
            rank = order.index(i) if i in order else 0
            y = h + (0.17 if rank % 2 else -0.17)
            for a, b in _runs((state_all[:, i] == 3) & (hole_all[:, i] == h) & ~through_all[:, i]):
                t0, t1 = t_all[a], t_all[b - 1]
                ax1.barh(y, max(t1 - t0, 0.05), left=t0, height=0.3, color=hole_colour(h), alpha=0.55,
                         edgecolor="black", linewidth=0.4)
                if view.n <= 40:
                    ax1.text(t0, y + 0.16, str(i + 1), fontsize=6, va="bottom")
            tc = crossings.get((i, name))
            if tc is not None:
                ax1.plot([tc], [y], marker="x", color="black", ms=5)
        tg = [e["t"] for e in grants if e.get("hole") == name]
        ax1.plot(tg, np.full(len(tg), h - 0.42), "|", color="green", ms=7)
        if h < occupancy.shape[1] and occupancy[:, h].max(initial=0) > 1:
            bad = view.t[occupancy[:, h] > 1]
            ax1.plot(bad, np.full(bad.shape, h - 0.42), "|", color="red", ms=9)
    ax1.set_yticks(range(lanes), names or ["-"])
    ax1.set_ylim(-0.7, lanes - 0.3)
    ax1.set_ylabel("hole")
    ax1.grid(axis="x", alpha=0.3)
    counts = np.stack([(view.state == s).sum(axis=1) for s in range(5)])
    ax2.stackplot(view.t, counts, colors=STATE_COLOURS, labels=STATE_NAMES, alpha=0.85)
    ax2.set_ylabel("UAVs per state")
    ax2.set_ylim(0, max(view.n, 1))
    ax2.legend(fontsize=7, loc="upper right", ncol=5)
    through = np.asarray(through_all)[view.idx]
    hole_v = view.hole
    for h, name in enumerate(names):
        ax3.step(view.t, (through & (hole_v == h)).sum(axis=1), where="post", color=hole_colour(h), label=f"via {name}")
        queue = [(e["t"], len(e.get("order") or [])) for e in rec.events
                 if e.get("kind") == "queue" and e.get("hole") == name and e.get("t") is not None]
        if queue:
            tq, nq = zip(*queue)
            ax3.step(tq, nq, where="post", color=hole_colour(h), ls="--", lw=0.8, label=f"queued at {name}")
    ax3.step(view.t, through.sum(axis=1), where="post", color="black", lw=1.5, label="total")
    ax3.set_ylabel("UAVs through / queued")
    ax3.set_ylim(0, max(view.n, 1) * 1.05)
    ax3.legend(fontsize=7, loc="upper left")
    ax3.grid(alpha=0.3)
    ax3.set_xlabel("time (s)")
    if len(view.t):
        ax3.set_xlim(float(view.t[0]), max(float(view.t[-1]), float(view.t[0]) + 1.0))
    return fig


FIGURES = {
    "trajectories": trajectories,
    "snapshots": snapshots,
    "speeds": speeds,
    "controls": controls,
    "distances": distances,
    "holes": holes,
}
