"""Figures from a flight record (``dgf-mav report DIR``), the same for sim and fly records.

Why a package of small modules: :mod:`data` turns a record into decimated arrays once,
:mod:`style` keeps every map drawn alike, :mod:`figures` holds one function per figure,
:mod:`animation` plays the top-down view over time (GIF, and MP4 where ffmpeg exists).
Rendering uses matplotlib's object API with the Agg canvas, never pyplot, so reports can be
made from worker processes and servers without a display and without global state.
"""
from __future__ import annotations

from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg

from dgf_mav.errors import InputError
from dgf_mav.record import read_record
from dgf_mav.analysis.report.animation import write_animation
from dgf_mav.analysis.report.data import make_view
from dgf_mav.analysis.report.figures import DPI, FIGURES

FORMATS = ("png", "svg", "pdf")

__all__ = ["DPI", "FIGURES", "FORMATS", "write_report"]


def write_report(record_dir: str | Path, *, fmt: str = "png", out_dir: str | Path | None = None,
                 max_points: int = 1500, animation: bool = True) -> list[Path]:
    """Write every figure of :data:`FIGURES`, then the animation; return the paths in that order."""
    if fmt not in FORMATS:
        raise InputError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    record = read_record(record_dir)
    if len(record.samples) == 0:
        raise InputError(f"{record_dir}: the record has no samples yet; nothing to plot")
    out = Path(out_dir) if out_dir is not None else Path(record_dir) / "report"
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError(f"--out {out}: cannot create directory: {err.strerror}") from None
    view = make_view(record, max_points=max_points)
    written = []
    for name, make in FIGURES.items():
        fig = make(view)
        FigureCanvasAgg(fig)
        path = out / f"{name}.{fmt}"
        fig.savefig(path, format=fmt, dpi=DPI, metadata={"Title": f"{record.mission.name} {name}"} if fmt != "png"
                    else None)
        written.append(path)
    if animation:
        written += write_animation(view, out)
    return written
