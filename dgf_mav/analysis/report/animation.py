"""The record as a short film: the top-down view over time, the way swarm results are shared.

A GIF is always written (matplotlib's Pillow writer; Pillow comes with matplotlib), an MP4
too where an ``ffmpeg`` executable is on the PATH. The film lasts at most ``max_frames /
fps`` seconds whatever the flight's length: rows are picked evenly in time and the caption
says how much faster than real time it runs. Frames are drawn by updating a few artists
(positions, colours, trails, captions) on a layout computed once, so a few hundred frames
take seconds, not minutes.
"""
from __future__ import annotations

import contextlib
import logging
import shutil
import subprocess
from pathlib import Path

import numpy as np
from PIL import Image
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from dgf_mav.analysis.report.data import STATE_NAMES, View
from dgf_mav.analysis.report.figures import map_figsize
from dgf_mav.analysis.report.style import STATE_COLOURS, draw_mission, hole_colour, map_limits, vehicle_colours

__all__ = ["ANIMATION_NAME", "animation_rows", "write_animation"]

ANIMATION_NAME = "animation"
log = logging.getLogger("dgf_mav.report")


def animation_rows(view: View, max_frames: int) -> np.ndarray:
    """Indices into the view's instants, evenly spaced in time, first and last included."""
    t = view.t
    if len(t) <= max_frames:
        return np.arange(len(t))
    wanted = np.linspace(float(t[0]), float(t[-1]), max_frames)
    return np.unique(np.clip(np.searchsorted(t, wanted), 0, len(t) - 1))


def _palette(first: Image.Image) -> Image.Image:
    """One GIF palette for the whole film: the first frame's colours plus every state and
    sub-swarm colour, which the first frame may not show yet (nobody passes at t = 0)."""
    colours = [*STATE_COLOURS, *(hole_colour(h) for h in range(9))]
    strip = Image.new("RGB", (first.width, 8 * len(colours)), "white")
    for k, colour in enumerate(colours):
        strip.paste(colour, (0, 8 * k, first.width, 8 * k + 8))
    both = Image.new("RGB", (first.width, first.height + strip.height))
    both.paste(first, (0, 0))
    both.paste(strip, (0, first.height))
    return both.quantize(colors=255, method=Image.Quantize.MEDIANCUT)


def _mp4(path: Path, size: tuple[int, int], fps: int) -> subprocess.Popen | None:
    """An ffmpeg process reading raw RGBA frames on stdin, or None without ffmpeg."""
    exe = shutil.which("ffmpeg")
    if exe is None:
        return None
    cmd = [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{size[0]}x{size[1]}",
           "-r", str(fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p",
           "-vcodec", "libx264", str(path)]
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def write_animation(view: View, out_dir: str | Path, *, fps: int = 10, max_frames: int = 200, dpi: int = 72,
                    trail_s: float = 8.0) -> list[Path]:
    """Write ``animation.gif`` (and ``animation.mp4`` with ffmpeg) into ``out_dir``."""
    rows = animation_rows(view, max_frames)
    if not len(rows):
        return []
    width, height = map_figsize(view, long_side=6.0)
    fig = Figure(figsize=(width, height), dpi=dpi, layout="constrained")
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    draw_mission(ax, view.mission)
    map_limits(ax, view)
    colours = vehicle_colours(view.final_hole)
    trails = LineCollection([], colors=colours, linewidths=0.8, alpha=0.55)
    ax.add_collection(trails)
    dots = ax.scatter(view.q[0, :, 1], view.q[0, :, 0], s=22 if view.n <= 60 else 8, c=[STATE_COLOURS[0]] * view.n,
                      edgecolors="black", linewidths=0.3, zorder=6)
    caption = ax.set_title("", fontsize=9)
    states = [Line2D([], [], ls="", marker="o", color=c, label=name) for name, c in zip(STATE_NAMES, STATE_COLOURS)]
    ax.legend(handles=states, fontsize=6, loc="lower right")
    duration = float(view.t[-1] - view.t[0])
    film = max(len(rows) / fps, 1e-9)
    speedup = duration / film if duration > 0 else 1.0
    names = view.hole_names
    through = np.asarray(view.record.through)[view.idx]
    head = f"{view.mission.name}  N={view.n}" + (f"  ×{speedup:.0f} real time" if speedup >= 1.5 else "")

    def draw(k: int) -> None:
        t = float(view.t[k])
        first = int(np.searchsorted(view.t, t - trail_s))
        seg = view.q[first : k + 1]
        trails.set_segments([np.column_stack([seg[:, i, 1], seg[:, i, 0]]) for i in range(view.n)])
        dots.set_offsets(np.column_stack([view.q[k, :, 1], view.q[k, :, 0]]))
        dots.set_facecolors([STATE_COLOURS[s] for s in np.clip(view.state[k].astype(int), 0, 4)])
        per_hole = "  ".join(f"{name}: {int((through[k] & (view.hole[k] == h)).sum())}" for h, name in enumerate(names))
        caption.set_text(f"{head}\nt = {t:5.1f} s   through {int(through[k].sum())}/{view.n}   {per_hole}")

    draw(int(rows[-1]))  # the widest caption: lay the figure out once, then keep it fixed
    canvas.draw()
    fig.set_layout_engine("none")
    moving = (trails, dots, caption)
    for artist in moving:
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    size = canvas.get_width_height()
    out = Path(out_dir)
    gif_path, mp4_path = out / f"{ANIMATION_NAME}.gif", out / f"{ANIMATION_NAME}.mp4"
    ffmpeg = _mp4(mp4_path, size, fps)
    frames: list[Image.Image] = []
    palette: Image.Image | None = None
    try:
        for k in rows:
            draw(int(k))
            canvas.restore_region(background)
            for artist in moving:
                ax.draw_artist(artist)
            rgba = bytes(canvas.buffer_rgba())
            if ffmpeg is not None and ffmpeg.stdin is not None and not ffmpeg.stdin.closed:
                try:
                    ffmpeg.stdin.write(rgba)
                except BrokenPipeError:  # ffmpeg gave up; its stderr says why, below
                    ffmpeg.stdin.close()
            rgb = Image.frombuffer("RGBA", size, rgba).convert("RGB")
            palette = palette or _palette(rgb)
            frames.append(rgb.quantize(palette=palette, dither=Image.Dither.NONE))
    finally:
        err = b""
        if ffmpeg is not None:
            with contextlib.suppress(BrokenPipeError, ValueError):
                _, err = ffmpeg.communicate()
    frames[0].save(gif_path, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0,
                   optimize=False)
    written = [gif_path]
    if ffmpeg is not None:
        if ffmpeg.returncode == 0:
            written.append(mp4_path)
        else:  # the GIF is there; a broken ffmpeg must not cost the report
            log.warning("ffmpeg could not write %s: %s", mp4_path, err.decode(errors="replace").strip()[:200])
    return written
