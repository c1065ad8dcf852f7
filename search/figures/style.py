"""The look of every figure: colours, markers, fonts, text, and saving.

Colours are fixed per technique, algorithm, solution and joint, so one technique or algorithm has
one colour in every figure; a batch's groups (configs) take ``GROUP_COLORS`` in turn instead, as
several groups may share an algorithm. Log axes get at least three labelled ticks whatever their
span (``log_axis``). Figures are saved atomically in any of ``FORMATS``, without the metadata
(dates, software versions) that would make two drawings of one folder differ. Drawing uses the
non-interactive Agg backend, so no screen is needed: the other modules of the package take
``plt`` from here, after the backend is chosen.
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

from search.results.files import atomic_write_bytes
from search.results.reader import ResultsDirError

__all__ = ["FORMATS", "TECHNIQUE_COLORS", "ALGORITHM_COLORS", "SOLUTION_COLORS", "JOINT_COLORS",
           "GROUP_COLORS", "Say", "say_stderr", "technique_color", "algorithm_color",
           "group_style", "check_formats", "plt"]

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
#: One colour per joint, for arms of up to 7 joints (the first three are the paper's joints').
JOINT_COLORS = ("#1b4f72", "#b9770e", "#7b241c", "#1e8449", "#6c3483", "#5d6d7e", "#148f77")

#: The groups of a batch, in turn: the Okabe-Ito palette (distinct to colour-blind eyes) without
#: its black (the lowest-work mark and the bound) and yellow (faint on white). Past six groups
#: the colours repeat with the next of ``LINESTYLES``.
GROUP_COLORS = ("#0072B2", "#E69F00", "#009E73", "#D55E00", "#56B4E9", "#CC79A7")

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


def group_style(index: int) -> tuple[str, str]:
    """(colour, line style) of the ``index``-th group of a batch: distinct for every group."""
    return (GROUP_COLORS[index % len(GROUP_COLORS)],
            LINESTYLES[(index // len(GROUP_COLORS)) % len(LINESTYLES)])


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
    """A log scale (:func:`log_axis`) on ``axis`` when the positive finite values span more than
    ``ratio``."""
    v = np.asarray(values, dtype=float).ravel()
    v = v[np.isfinite(v) & (v > 0)]
    if v.size and v.max() / v.min() > ratio:
        log_axis(ax, axis)
        return True
    return False


def sci(ax, axis: str = "y") -> None:
    formatter = ticker.ScalarFormatter(useMathText=True)
    formatter.set_powerlimits((-3, 4))
    (ax.yaxis if axis == "y" else ax.xaxis).set_major_formatter(formatter)


def _digits(value: float) -> int:
    """The fewest significant digits (1 to 6) that give ``value`` back."""
    for digits in range(1, 6):
        if abs(float(f"{value:.{digits}g}") - value) <= 1e-9 * abs(value):
            return digits
    return 6


def tick_text(value: float, scientific: bool | None = None) -> str:
    """A tick label: 2e-5, 1.5e4, 0.05, 300, with the fewest digits that give the value back.

    Args:
        scientific: mantissa and exponent (2e-5, 1e3); plain (0.05, 1000); None: plain within
            [1e-2, 1e4) only.
    """
    value = float(value)
    if value <= 0 or not np.isfinite(value):
        return ""
    digits = _digits(value)
    if scientific is None:
        scientific = not 1e-2 <= value < 1e4
    if scientific:
        mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    return np.format_float_positional(value, precision=digits, unique=False, fractional=False,
                                      trim="-")


class LogTickFormatter(ticker.Formatter):
    """Log-axis tick labels in one style per axis: plain when every visible tick lies in
    [1e-2, 1e4), else all as 2e-5 or 1e4 (never 8000 beside 1e4)."""

    scientific = False

    def set_locs(self, locs):
        super().set_locs(locs)
        locs = np.asarray(locs, dtype=float)
        if self.axis is not None:
            low, high = sorted(self.axis.get_view_interval())
            inside = locs[(locs >= low * (1 - 1e-9)) & (locs <= high * (1 + 1e-9))]
            locs = inside if inside.size else locs
        locs = locs[np.isfinite(locs) & (locs > 0)]
        self.scientific = bool(locs.size) and not bool(np.all((locs >= 1e-2) & (locs < 1e4)))

    def __call__(self, value, pos=None):
        return tick_text(value, self.scientific)


#: The fewest labelled ticks of a log axis, and the most it takes when it can choose.
MIN_TICKS, MAX_TICKS = 3, 8

#: Ticks per decade a log axis tries, finest first (the finest that labels at most
#: ``MAX_TICKS`` within the limits is taken).
LOG_SUBS = ((1.0, 2.0, 3.0, 5.0), (1.0, 2.0, 5.0), (1.0,))


class LogTickLocator(ticker.LogLocator):
    """Ticks of a log axis: at 1, 2, 3 and 5 per decade, fewer per decade over many decades,
    and evenly spaced (1.2, 1.4, 1.6) over a span too short to hold ``MIN_TICKS`` of those: at
    least ``MIN_TICKS`` labels within the limits, whatever the span."""

    def __init__(self):
        super().__init__(base=10.0, subs=LOG_SUBS[0])

    def tick_values(self, vmin, vmax):
        if vmin <= 0 or not (np.isfinite(vmin) and np.isfinite(vmax)):
            return super().tick_values(vmin, vmax)
        low, high = sorted((vmin, vmax))

        def inside(ticks):
            return int(np.sum((ticks >= low * (1 - 1e-9)) & (ticks <= high * (1 + 1e-9))))

        found = []
        with np.errstate(over="ignore", under="ignore"):    # decades beyond a float's range
            for subs in LOG_SUBS:
                self.set_params(subs=subs)
                found.append(super().tick_values(low, high))
        self.set_params(subs=LOG_SUBS[0])
        if high < 10 * low:                          # evenly spaced ticks look even here
            for bins in (5, 8):
                even = ticker.MaxNLocator(nbins=bins, steps=[1, 2, 5, 10]).tick_values(low, high)
                found.append(even[even > 0])
        for ticks in found:
            if MIN_TICKS <= inside(ticks) <= MAX_TICKS:
                return ticks
        enough = [ticks for ticks in found if inside(ticks) >= MIN_TICKS]
        if enough:                                   # many decades: the fewest ticks
            return min(enough, key=inside)
        return np.geomspace(low, high, MIN_TICKS)


def log_axis(ax, axis: str) -> None:
    """A log axis with at least ``MIN_TICKS`` labelled ticks (:class:`LogTickLocator`), labelled
    compactly and alike (:class:`LogTickFormatter`; the default 10^x labels of a sub-decade span
    collide)."""
    (ax.set_xscale if axis == "x" else ax.set_yscale)("log")
    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_locator(LogTickLocator())
    target.set_major_formatter(LogTickFormatter())
    target.set_minor_locator(ticker.LogLocator(base=10, subs=np.arange(1.0, 10.0)))
    target.set_minor_formatter(ticker.NullFormatter())
