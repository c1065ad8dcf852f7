"""The look of every figure: colours, markers, fonts, text, and saving.

Colours are fixed per technique, algorithm, solution and joint, so one technique or algorithm has
one colour in every figure. Figures are saved atomically in any of ``FORMATS``, without the
metadata (dates, software versions) that would make two drawings of one folder differ. Drawing
uses the non-interactive Agg backend, so no screen is needed: the other modules of the package
take ``plt`` from here, after the backend is chosen.
"""
from __future__ import annotations

import io
import sys
import textwrap
from pathlib import Path
from typing import Callable, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import ticker  # noqa: E402

import numpy as np  # noqa: E402

from ..results import atomic_write_bytes  # noqa: E402
from ..rundir import ResultsDirError  # noqa: E402

__all__ = ["FORMATS", "TECHNIQUE_COLORS", "ALGORITHM_COLORS", "SOLUTION_COLORS", "JOINT_COLORS",
           "Say", "say_stderr", "technique_color", "algorithm_color", "check_formats", "plt"]

FORMATS = ("png", "pdf", "svg")

#: One colour per paper technique, in every figure.
TECHNIQUE_COLORS = {"a+a-": "#d62728", "cos_var": "#1f77b4", "linear": "#2ca02c",
                    "bilinear": "#9467bd"}

TECHNIQUE_MARKERS = {"a+a-": "s", "cos_var": "D", "linear": "^", "bilinear": "v"}

#: One colour per search algorithm, in every figure.
ALGORITHM_COLORS = {"random": "#7f7f7f", "ga": "#ff7f0e", "nsga2": "#17becf"}

#: The highlighted solutions of a front.
SOLUTION_COLORS = {"best_work": "#000000", "knee": "#e6ab02", "lowest_peak": "#e377c2"}

SOLUTION_MARKERS = {"best_work": "*", "knee": "P", "lowest_peak": "X"}

#: Joints in time histories (a palette shared with no technique or algorithm).
#: One colour per joint, for arms of up to 6 links (the first three are the paper's joints').
JOINT_COLORS = ("#1b4f72", "#b9770e", "#7b241c", "#1e8449", "#6c3483", "#5d6d7e")

LINESTYLES = ("-", "--", ":", "-.")

#: Dash patterns of the techniques' reference lines: linear and bilinear (0.5% apart) dash in
#: turns, so where they coincide both colours still show.
TECHNIQUE_DASHES = {"linear": (0, (5, 5)), "bilinear": (5, (5, 5))}

BOUND_COLOR = "#000000"

DPI = 110

#: Characters per line of a wrapped figure title (long batch and run names).
TITLE_WIDTH = 64

STYLE = {"font.size": 9, "axes.titlesize": 10, "axes.labelsize": 9, "legend.fontsize": 8,
         "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6,
         "axes.spines.top": False, "axes.spines.right": False, "figure.dpi": DPI,
         "savefig.dpi": DPI, "axes.formatter.use_mathtext": True,
         "axes.formatter.limits": (-3, 4)}

Say = Callable[[str], None]


def say_stderr(text: str) -> None:
    """One progress line on stderr, as the ``search`` command writes them."""
    print(f"search: {text}", file=sys.stderr, flush=True)


def tell(say: Say | None, text: str) -> None:
    if say is not None:
        say(text)


def wrap(title: str, width: int = TITLE_WIDTH) -> str:
    """A title broken into lines of at most ``width`` characters (explicit newlines kept)."""
    return "\n".join(textwrap.fill(line, width, break_on_hyphens=False)
                     for line in title.split("\n"))


def num(value: float, digits: int = 3) -> str:
    """A number for a label: ``digits`` significant digits, as 1.23e-5 when small or large."""
    value = float(value)
    if value == 0 or not np.isfinite(value) or 1e-2 <= abs(value) < 1e4:
        return f"{value:.{digits}g}"
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def technique_color(name: str) -> str:
    return TECHNIQUE_COLORS.get(name, "#8c564b")


def algorithm_color(name: str) -> str:
    return ALGORITHM_COLORS.get(name, "#8c564b")


def check_formats(formats: Sequence[str]) -> tuple[str, ...]:
    """The figure formats asked for, lower case, each once.

    Raises:
        ResultsDirError: for an unknown format, or none.
    """
    if isinstance(formats, str):
        formats = (formats,)
    formats = tuple(dict.fromkeys(f.lower().lstrip(".") for f in formats))
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or not formats:
        raise ResultsDirError(f"unknown figure format(s) {', '.join(unknown) or '(none)'}; "
                              f"choose from {', '.join(FORMATS)}")
    return formats

_METADATA = {"png": {"Software": None}, "pdf": {"CreationDate": None, "Producer": None},
             "svg": {"Date": None}}


def save(fig, out: Path, stem: str, formats: Sequence[str]) -> list[Path]:
    """Save ``fig`` as ``out/stem.<format>`` for each format, atomically; close it."""
    paths = []
    try:
        for fmt in formats:
            buffer = io.BytesIO()
            with plt.rc_context(STYLE):
                fig.savefig(buffer, format=fmt, metadata=_METADATA.get(fmt))
            path = out / f"{stem}.{fmt}"
            atomic_write_bytes(path, buffer.getvalue())
            paths.append(path)
    finally:
        plt.close(fig)
    return paths


def new_figure(*args, **kwargs):
    return plt.figure(*args, layout="constrained", **kwargs)


def log_if_spans(ax, values, axis: str = "y", ratio: float = 20.0) -> bool:
    """Log scale on ``axis`` when the positive finite values span more than ``ratio``."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    if v.size and v.max() / v.min() > ratio:
        (ax.set_yscale if axis == "y" else ax.set_xscale)("log")
        return True
    return False


def sci(ax, axis: str = "y") -> None:
    formatter = ticker.ScalarFormatter(useMathText=True)
    formatter.set_powerlimits((-3, 4))
    (ax.yaxis if axis == "y" else ax.xaxis).set_major_formatter(formatter)


def tick_text(value: float, _position=None) -> str:
    """A log-axis tick label: 2e-5, 0.05, 300 (one significant digit, as the ticks are)."""
    if value <= 0 or not np.isfinite(value):
        return ""
    if 1e-2 <= value < 1e4:
        return f"{value:.3g}"
    mantissa, exponent = f"{value:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def log_axis(ax, axis: str) -> None:
    """A log axis with ticks at 1, 2, 3 and 5 per decade, labelled compactly (the default
    10^x labels of a sub-decade span collide)."""
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_locator(ticker.LogLocator(base=10, subs=(1.0, 2.0, 3.0, 5.0)))
    target.set_major_formatter(ticker.FuncFormatter(tick_text))
    target.set_minor_locator(ticker.LogLocator(base=10, subs=np.arange(1.0, 10.0)))
    target.set_minor_formatter(ticker.NullFormatter())
