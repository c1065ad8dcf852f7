"""Figures of results folders, drawn from the saved files alone.

``search.figures.draw.draw`` loads a folder once (``search.results.reader``) and hands it to ``draw_run``,
``draw_table1`` or ``draw_batch``, which write every registered figure of its kind into
``DIR/plots/``. Nothing is
searched again: trajectories are rebuilt from ``config.yaml`` and the saved genes
(``best.json``, ``pareto.csv``), and the paper's techniques from the config, each a single cheap
evaluation.

One module per kind of figure:

* ``trajectory``: a motion's time histories, stick figure and animation, and motions compared;
* ``run``: a search run's convergence and front;
* ``table1``: the Table 1 bars;
* ``batch``: a batch's convergence, final works and fronts;
* ``style`` (colours, fonts, saving) and ``marks`` (the reference lines and markers run and
  batch figures share) serve them;
* ``registry``: the figures (``register`` adds one), and which files are figures;
* ``catalogue``: the figures shipped, registered, and ``draw_run``, ``draw_table1``,
  ``draw_batch``.

Long phases (the figures of a folder, a GIF) announce themselves in one line through ``say``
(by default :func:`say_stderr`; ``None`` for silence).

The names below are loaded on first use: importing ``search.figures.registry`` loads no
plotting library.
"""
from __future__ import annotations

#: The package's modules, which the import system looks up before importing them.
_MODULES = ("style", "marks", "registry", "trajectory", "run", "table1", "batch",
            "catalogue")


def __getattr__(name: str):
    if name in _MODULES:     # not imported yet: let the import system import it
        raise AttributeError(name)
    from search.figures import batch, catalogue, registry, run, style, table1, trajectory
    for module in (style, registry, trajectory, run, table1, batch, catalogue):
        if name in module.__all__:
            return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    from search.figures import batch, catalogue, registry, run, style, table1, trajectory
    return sorted({*globals(), *(name for module in (style, registry, trajectory, run, table1,
                                                     batch, catalogue)
                                 for name in module.__all__)})
