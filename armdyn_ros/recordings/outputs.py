"""Files for one recording in ``--output DIR``: the time-series table and the plots.

Table (``<name>.csv`` or ``<name>.parquet``), one row per accepted message:
``stamp`` (header stamp, s), ``log_time`` (ns), then per joint ``<j>.q``
(rad or m), ``<j>.qd``, ``<j>.qdd`` (the node's estimate), ``<j>.tau`` (N·m
or N), ``<j>.gravity``, ``<j>.effort`` (recorded; empty/NaN if not),
``<j>.residual`` (effort − τ), ``<j>.external`` (observer τ_ext, when it
ran), then ``fx fy fz tx ty tz`` (base wrench, N and N·m, base frame),
``kinematic_index``, ``dynamic_index``, ``near_singular`` (filled at the
manipulability rate, empty elsewhere).  Parquet needs ``pyarrow``.

Plots (PNG, Matplotlib Agg through ``Figure`` objects, as the demo's), every
time axis in seconds since the recording's first message (its UTC time and
header stamp in the title): ``<name>_torques.png`` (τ, G and recorded effort
per joint, the URDF limits dashed, shaded where τ or the effort exceeds
them), ``<name>_base_wrench.png`` and ``<name>_manipulability.png`` (the
demo's ``plots`` functions; near-singular samples shaded),
``<name>_residual.png`` when efforts were recorded: the residual and the
observer's τ_ext with ONE sign convention, the observer's (model − measured:
τ − effort, + = the environment drives the joint in +), the residual
threshold dashed and the time above it shaded, a y range of at least ±1 N·m
so that round-off noise stays flat.  They are drawn from at most
``PLOT_POINTS`` samples per series (every k-th message; peaks are in the
summary).

Every file is written to a temporary name in DIR and renamed when complete.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

PLOT_POINTS = 20000


class TableError(RuntimeError):
    """The table format cannot be written here (e.g. pyarrow missing for parquet)."""


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")


def columns(joint_names: list[str], external: bool) -> list[str]:
    fields = ["q", "qd", "qdd", "tau", "gravity", "effort", "residual"] + (["external"] if external else [])
    return (["stamp", "log_time"] + [f"{j}.{f}" for j in joint_names for f in fields]
            + ["fx", "fy", "fz", "tx", "ty", "tz", "kinematic_index", "dynamic_index",
               "near_singular"])


def _matrix(out, log_ns, external: bool) -> np.ndarray:
    k, n = out.q.shape
    per_joint = [out.q, out.v, out.acceleration, out.torque, out.gravity, out.effort, out.residual]
    if external:
        per_joint.append(out.external if out.external is not None else np.full((k, n), np.nan))
    stacked = np.stack(per_joint, axis=2).reshape(k, -1)   # joint-major, field-minor
    flags = np.where(np.isnan(out.kinematic_index), np.nan, out.near_singular.astype(float))
    return np.column_stack([out.t, log_ns.astype(float), stacked, out.base_wrench,
                            out.kinematic_index, out.dynamic_index, flags])


class Table:
    """Appends blocks to a CSV or Parquet file; ``finish`` renames it into place."""

    def __init__(self, path: Path, joint_names: list[str], external: bool, fmt: str = "csv"):
        self.path, self.fmt, self.external = Path(path), fmt, external
        self.names = columns(joint_names, external)
        self.tmp = _tmp(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "parquet":
            try:
                import pyarrow as pa
                import pyarrow.parquet as pq
            except ImportError:
                raise TableError("--format parquet needs pyarrow (pip install pyarrow)") from None
            self._pa = pa
            schema = pa.schema([(c, pa.int64() if c == "log_time" else pa.float64())
                                for c in self.names])
            self._writer = pq.ParquetWriter(str(self.tmp), schema)
        else:
            self._handle = open(self.tmp, "w", encoding="utf-8", newline="")
            self._fmt = ",".join(["%.17g", "%d"] + ["%.17g"] * (len(self.names) - 2))
            csv.writer(self._handle).writerow(self.names)

    def write(self, out, log_ns: np.ndarray) -> None:
        if not len(out.t):
            return
        data = _matrix(out, log_ns, self.external)
        if self.fmt == "parquet":
            arrays = [self._pa.array(log_ns.astype(np.int64)) if name == "log_time"
                      else self._pa.array(data[:, i]) for i, name in enumerate(self.names)]
            self._writer.write_table(self._pa.Table.from_arrays(arrays, names=self.names))
        else:   # %r-exact doubles (17 significant digits), NaN as an empty cell, log time as int
            fmt = self._fmt
            rows = data.tolist()
            ints = log_ns.tolist()
            for row, ns in zip(rows, ints):
                row[1] = ns
            text = "\n".join([fmt % tuple(row) for row in rows])
            self._handle.write(text.replace("nan", "") + "\n")

    def finish(self) -> Path:
        if self.fmt == "parquet":
            self._writer.close()
        else:
            self._handle.close()
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        try:
            self._writer.close() if self.fmt == "parquet" else self._handle.close()
        finally:
            self.tmp.unlink(missing_ok=True)


class PlotSeries:
    """Every ``stride``-th message of the series the plots show (stride fixed by the count)."""

    def __init__(self, expected: int):
        self.stride = max(1, -(-int(expected) // PLOT_POINTS))
        self.parts: dict[str, list] = {k: [] for k in (
            "t", "torque", "gravity", "effort", "residual", "external", "wrench")}
        self.manip: dict[str, list] = {"t": [], "kin": [], "dyn": [], "sing": []}
        self._offset = 0

    def add(self, out) -> None:
        k = len(out.t)
        pick = np.arange((-self._offset) % self.stride, k, self.stride)
        self._offset += k
        p = self.parts
        p["t"].append(out.t[pick])
        p["torque"].append(out.torque[pick])
        p["gravity"].append(out.gravity[pick])
        p["effort"].append(out.effort[pick])
        p["residual"].append(out.residual[pick])
        p["wrench"].append(out.base_wrench[pick])
        if out.external is not None:
            p["external"].append(out.external[pick])
        due = ~np.isnan(out.kinematic_index)
        for key, arr in (("t", out.t), ("kin", out.kinematic_index), ("dyn", out.dynamic_index),
                         ("sing", out.near_singular)):
            self.manip[key].append(arr[due])

    def arrays(self) -> dict:
        return {k: np.concatenate(v) if v else None for k, v in self.parts.items()}


def _save(fig: Figure, path: Path) -> Path:
    tmp = _tmp(path)
    fig.savefig(tmp, dpi=110, format="png")
    os.replace(tmp, path)
    return path


def start_label(t0: float) -> str:
    """The recording's first header stamp as UTC time and as seconds (the plots' t = 0)."""
    from .summary import utc_text
    return f"t = 0 at the first message, {utc_text(t0)} (header stamp {t0:.3f} s)"


def _over(ax, t, x, bound, color: str) -> bool:
    """Shade where |x| > bound (bound > 0), over the whole height of ``ax``; True if any."""
    mask = np.abs(x) > bound
    if mask.any():
        ax.fill_between(t, 0.0, 1.0, where=mask, transform=ax.get_xaxis_transform(),
                        color=color, alpha=0.18, lw=0.0, step="mid")
    return bool(mask.any())


def _joint_grid(t, series: list, labels: list, names: list[str], bounds, bound_label: str,
                shade_series: dict[int, str], title: str, ylabel: str,
                min_span: float = 0.0) -> Figure:
    """Per-joint axes: ``series`` (k, n) each (None = absent), ±``bounds[j]`` dashed
    (``bound_label``) with the time where series i of ``shade_series`` ({i: short
    name}) exceeds them shaded in its colour, a y range of at least
    ±max(bound, ``min_span``) (so that noise stays flat)."""
    from ..demo.plots import finish_joint_grid, joint_grid
    fig, axes, cols = joint_grid(len(names))
    colors = ("black", "tab:green", "tab:blue", "tab:red")
    shaded: set[int] = set()
    for j, ax in enumerate(axes):
        for (data, label, color) in zip(series, labels, colors):
            if data is not None and np.isfinite(data[:, j]).any():
                ax.plot(t, data[:, j], lw=1.0, color=color, label=label)
        bound = None if bounds is None else float(bounds[j])
        if bound is not None and np.isfinite(bound) and bound > 0.0:
            for sign in (1, -1):
                ax.axhline(sign * bound, color="tab:red", ls="--", lw=0.8,
                           label=bound_label if sign > 0 else None)
            for i in shade_series:
                if series[i] is not None and _over(ax, t, series[i][:, j], bound, colors[i]):
                    shaded.add(i)
        span = max(bound if bound is not None and np.isfinite(bound) else 0.0, min_span)
        if span > 0.0:
            low, high = ax.get_ylim()
            ax.set_ylim(min(low, -1.15 * span), max(high, 1.15 * span))
        ax.set_title(names[j], fontsize=10, loc="left")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    for i in sorted(shaded):   # one legend entry per shaded series, wherever it was shaded
        axes[0].fill_between([], [], [], color=colors[i], alpha=0.18, lw=0.0,
                             label=f"|{shade_series[i]}| beyond it")
    finish_joint_grid(fig, axes, cols, "time since the recording's start [s]")
    fig.suptitle(title, fontsize=12)
    return fig


def write_plots(folder: Path, stem: str, series: PlotSeries, names: list[str], limits,
                total_mass: float, gravity, base_frame: str, threshold=None) -> list[Path]:
    """The recording's PNG files (module doc); returns their paths.

    Every time axis is the time since the recording's first message (its UTC
    time and header stamp in the title); ``threshold`` (n,) N·m is the
    residual/τ_ext threshold of the summary's intervals (None or 0 = not drawn).
    """
    from ..demo import plots   # the demo's figures (no ROS)
    data = series.arrays()
    t_abs = data["t"]
    if t_abs is None or not t_abs.size:
        return []
    t0 = float(t_abs[0])
    t = t_abs - t0
    start = start_label(t0)
    folder.mkdir(parents=True, exist_ok=True)
    written = [_save(_joint_grid(
        t, [data["torque"], data["gravity"], data["effort"]],
        ["τ (~/joint_torques)", "G(q) (~/gravity_torques)", "recorded effort"],
        names, limits, "URDF effort limit", {0: "τ", 2: "effort"},
        f"{stem}: joint torques; shaded where τ or the recorded effort exceeds the URDF limit\n"
        f"{start}", "τ [N·m]"), folder / f"{stem}_torques.png")]
    wrench_path = folder / f"{stem}_base_wrench.png"
    tmp = _tmp(wrench_path)
    plots.base_wrench_figure(tmp, t, data["wrench"], total_mass, gravity, base_frame,
                             title=f"{stem}: base wrench (the robot on its mount); time since "
                                   f"the recording's start\n{start}")
    os.replace(tmp, wrench_path)
    written.append(wrench_path)
    m = {k: np.concatenate(v) for k, v in series.manip.items()}
    if m["t"].size:
        path = folder / f"{stem}_manipulability.png"
        tmp = _tmp(path)
        plots.manipulability_figure(tmp, m["t"] - t0, m["kin"], m["dyn"], m["sing"],
                                    title=f"{stem}: manipulability of the tip; time since the "
                                          f"recording's start\n{start}\n")
        os.replace(tmp, path)
        written.append(path)
    if np.isfinite(data["residual"]).any():
        # one sign convention, the observer's: external torque = model − measured (τ − effort),
        # + = the environment drives the joint positively
        series_list = [-data["residual"], None, None, None]
        labels = ["residual τ − effort", "", "", ""]
        if data["external"] is not None:
            series_list[3], labels[3] = data["external"], "observer τ_ext"
        bounds = None if threshold is None else np.asarray(threshold, dtype=float)
        written.append(_save(_joint_grid(
            t, series_list, labels, names, bounds, "residual threshold",
            {0: "residual", 3: "τ_ext"},
            f"{stem}: external torque, model − measured (both curves; + = the environment "
            f"drives the joint in +), threshold dashed, time above it shaded\n{start}", "[N·m]",
            min_span=1.0), folder / f"{stem}_residual.png"))
    return written
