"""Trajectories and joint states in files (YAML, CSV) and as text tables (ROS-free).

Units: time in s from the start of the trajectory; positions rad (m for
prismatic joints), velocities rad/s (m/s), accelerations rad/s² (m/s²),
efforts N·m (N).  Every array is (points, joints) in ``joint_names`` order.

**CSV** — one header line, then one line per point; ``#`` starts a comment line::

    time,joint1,joint2,joint1.vel,joint2.vel,joint1.acc,joint2.acc
    0.0,0.0,0.0,0.0,0.0,0.0,0.0
    0.1,0.05,0.02,1.0,0.4,0.0,0.0

The first column is ``time``; a bare joint name (or ``<joint>.pos``) is a
position, the suffixes ``.vel``, ``.acc`` and ``.eff`` mark velocities,
accelerations and efforts.  A field present for one joint must be present for
all.  An effort input (``armdyn call simulate --input``) uses ``.eff`` columns
and needs no positions.

**YAML** — the ROS field names of ``trajectory_msgs/JointTrajectoryPoint``::

    joint_names: [joint1, joint2]
    points:
      - {time_from_start: 0.0, positions: [0.0, 0.0]}
      - {time_from_start: 0.1, positions: [0.05, 0.02], velocities: [1.0, 0.4]}

(``time`` is accepted for ``time_from_start``; ``velocities``,
``accelerations`` and ``effort`` are optional but, when used, on every
point.)  A **state** file (one ``sensor_msgs/JointState``) is::

    name: [joint1, joint2]        # or joint_names
    position: [0.1, -0.3]
    velocity: [0.0, 0.0]          # optional, zero when absent

or with per-joint mappings: ``position: {joint1: 0.1, joint2: -0.3}``.
Outputs written here read back with the same functions.

**Contacts** (``armdyn call simulate`` with surfaces): per (frame, surface)
pair, CSV columns ``contact.<frame>.<surface>.state`` (0 SEPARATED,
1 STICKING, 2 SLIDING), ``.fx``, ``.fy``, ``.fz`` (N, BY the surface ON the
robot, base axes) and ``.gap`` (m); in YAML each point gets ``contacts:``, a
list of ``{frame, surface, state, force, gap}`` (state by name).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field

import numpy as np
import yaml

#: trajectory fields: (attribute, CSV suffix, YAML key, table label)
FIELDS = (
    ("positions", "pos", "positions", "q"),
    ("velocities", "vel", "velocities", "qd"),
    ("accelerations", "acc", "accelerations", "qdd"),
    ("effort", "eff", "effort", "tau"),
)
_SUFFIX = {suffix: attr for attr, suffix, _, _ in FIELDS}


STATE_NAMES = ("SEPARATED", "STICKING", "SLIDING")
#: contact columns per pair in CSV: suffix -> (attribute, component)
CONTACT_COLUMNS = (("state", "state", None), ("fx", "force", 0), ("fy", "force", 1),
                   ("fz", "force", 2), ("gap", "gap", None))


@dataclass
class ContactColumns:
    """Contacts per point and (frame, surface) pair: state (k, p), force (k, p, 3) N, gap (k, p) m."""

    pairs: list
    state: np.ndarray
    force: np.ndarray
    gap: np.ndarray


@dataclass
class Trajectory:
    """A joint trajectory: ``times`` (k,) s and (k, n) arrays; absent fields are None."""

    joint_names: list[str]
    times: np.ndarray
    positions: np.ndarray | None = None
    velocities: np.ndarray | None = None
    accelerations: np.ndarray | None = None
    effort: np.ndarray | None = None
    contacts: ContactColumns | None = None

    @property
    def present(self) -> list[str]:
        return [attr for attr, *_ in FIELDS if getattr(self, attr) is not None]


@dataclass
class JointStateData:
    """One joint state: names, position (n,), velocity (n,) (zeros when not given)."""

    names: list[str]
    position: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(0))


# ------------------------------------------------------------------ parsing
def _number(text, what: str) -> float:
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise ValueError(f"{what}: expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"{what}: not finite ({text!r})")
    return value


def parse_assignments(text: str, what: str) -> dict[str, float]:
    """``"j1=0.1,j2=-0.2"`` -> {"j1": 0.1, "j2": -0.2}; ``ValueError`` naming ``what``."""
    result: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ValueError(f"{what}: expected joint=value, got {item!r}")
        if name in result:
            raise ValueError(f"{what}: joint '{name}' given twice")
        result[name] = _number(value.strip(), f"{what} {name}")
    if not result:
        raise ValueError(f"{what}: no joint=value pairs")
    return result


def parse_vector(text: str, size: int, what: str) -> list[float]:
    """``"0,0,-9.81"`` -> [0.0, 0.0, -9.81] with exactly ``size`` numbers."""
    values = [_number(x.strip(), what) for x in text.split(",") if x.strip()]
    if len(values) != size:
        raise ValueError(f"{what}: expected {size} comma-separated numbers, got {len(values)}")
    return values


def _check_names(names, what: str) -> list[str]:
    if not isinstance(names, list) or not names or not all(isinstance(n, str) and n for n in names):
        raise ValueError(f"{what}: expected a non-empty list of joint names")
    if len(set(names)) != len(names):
        raise ValueError(f"{what}: duplicate joint names")
    return names


def _read_text(path: str) -> str:
    try:
        with open(path, encoding="utf-8") as handle:
            return handle.read()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read ({type(exc).__name__}: {exc})") from None


def _load_yaml(path: str) -> dict:
    try:
        doc = yaml.safe_load(_read_text(path))
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a YAML mapping at the top level")
    return doc


def read_trajectory(path: str) -> Trajectory:
    """A trajectory from a ``.csv`` or ``.yaml``/``.yml`` file (format in the module doc)."""
    if path.lower().endswith(".csv"):
        return trajectory_from_csv(_read_text(path), path)
    if path.lower().endswith((".yaml", ".yml")):
        return trajectory_from_dict(_load_yaml(path), path)
    raise ValueError(f"{path}: unknown file type, expected .csv, .yaml or .yml")


def trajectory_from_csv(text: str, what: str = "csv") -> Trajectory:
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    rows = [[cell.strip() for cell in row] for row in csv.reader(lines)]
    if len(rows) < 2:
        raise ValueError(f"{what}: expected a header line and at least one data line")
    header, data = rows[0], rows[1:]
    if header[0] != "time":
        raise ValueError(f"{what}: the first column must be 'time', got {header[0]!r}")
    columns: dict[str, dict[str, int]] = {}
    names: list[str] = []
    contact_cols: dict[tuple[str, str], dict[str, int]] = {}
    for index, label in enumerate(header[1:], start=1):
        if label.startswith("contact."):
            pair, _, suffix = label[len("contact."):].rpartition(".")
            frame, _, surface = pair.rpartition(".")
            if not frame or suffix not in {c for c, _, _ in CONTACT_COLUMNS}:
                raise ValueError(f"{what}: column {label!r}: expected "
                                 f"contact.<frame>.<surface>.state|fx|fy|fz|gap")
            contact_cols.setdefault((frame, surface), {})[suffix] = index
            continue
        joint, _, suffix = label.rpartition(".")
        if not joint or suffix not in _SUFFIX:
            joint, suffix = label, "pos"
        attr = _SUFFIX[suffix]
        if not joint:
            raise ValueError(f"{what}: empty column name at column {index + 1}")
        if joint in columns.get(attr, {}):
            raise ValueError(f"{what}: column {label!r} appears twice")
        columns.setdefault(attr, {})[joint] = index
        if joint not in names:
            names.append(joint)
    for attr, cols in columns.items():
        missing = [n for n in names if n not in cols]
        if missing:
            raise ValueError(f"{what}: {attr} given for some joints but not for {', '.join(missing)}")
    table = np.empty((len(data), len(header)))
    for r, row in enumerate(data):
        if len(row) != len(header):
            raise ValueError(f"{what}: line {r + 2} has {len(row)} values, the header {len(header)}")
        table[r] = [_number(cell, f"{what}: line {r + 2} column {header[c]!r}")
                    for c, cell in enumerate(row)]
    traj = Trajectory(names, table[:, 0].copy())
    for attr, cols in columns.items():
        setattr(traj, attr, table[:, [cols[n] for n in names]])
    if contact_cols:
        for pair, cols in contact_cols.items():
            if len(cols) != len(CONTACT_COLUMNS):
                raise ValueError(f"{what}: contact.{pair[0]}.{pair[1]}: expected the columns "
                                 f"state, fx, fy, fz, gap")
        pairs = list(contact_cols)
        col = lambda key: table[:, [contact_cols[p][key] for p in pairs]]  # noqa: E731
        traj.contacts = ContactColumns(pairs, col("state").round().astype(np.uint8),
                                       np.stack([col("fx"), col("fy"), col("fz")], axis=2),
                                       col("gap"))
    return traj


def trajectory_from_dict(doc: dict, what: str = "yaml") -> Trajectory:
    names = _check_names(doc.get("joint_names"), f"{what}: joint_names")
    points = doc.get("points")
    if not isinstance(points, list) or not points:
        raise ValueError(f"{what}: expected a non-empty list 'points'")
    times, arrays = [], {attr: [] for attr, *_ in FIELDS}
    for k, point in enumerate(points):
        if not isinstance(point, dict):
            raise ValueError(f"{what}: points[{k}] is not a mapping")
        t = point.get("time_from_start", point.get("time"))
        times.append(_number(t, f"{what}: points[{k}].time_from_start"))
        for attr, _, key, _ in FIELDS:
            if key in point:
                values = point[key]
                if not isinstance(values, list) or len(values) != len(names):
                    raise ValueError(f"{what}: points[{k}].{key}: expected {len(names)} numbers")
                arrays[attr].append([_number(v, f"{what}: points[{k}].{key}") for v in values])
    traj = Trajectory(names, np.array(times))
    for attr, rows in arrays.items():
        if rows and len(rows) != len(points):
            raise ValueError(f"{what}: {attr} given on {len(rows)} of {len(points)} points")
        if rows:
            setattr(traj, attr, np.array(rows))
    return traj


def read_state(path: str) -> JointStateData:
    """A joint state from a YAML file (format in the module doc)."""
    return state_from_dict(_load_yaml(path), path)


def state_from_dict(doc: dict, what: str = "state") -> JointStateData:
    names = doc.get("name", doc.get("joint_names"))
    position = doc.get("position", doc.get("positions"))
    velocity = doc.get("velocity", doc.get("velocities"))
    if isinstance(position, dict):
        names = _check_names(list(position), f"{what}: position")
        position = [position[n] for n in names]
        if isinstance(velocity, dict):
            unknown = [n for n in velocity if n not in names]
            if unknown:
                raise ValueError(f"{what}: velocity for unknown joint(s) {', '.join(unknown)}")
            velocity = [velocity.get(n, 0.0) for n in names]
    names = _check_names(names, f"{what}: name")
    vectors = []
    for key, values in (("position", position), ("velocity", velocity)):
        if values is None and key == "velocity":
            values = [0.0] * len(names)
        if not isinstance(values, list) or len(values) != len(names):
            raise ValueError(f"{what}: {key}: expected {len(names)} numbers")
        vectors.append(np.array([_number(v, f"{what}: {key}") for v in values]))
    return JointStateData(names, vectors[0], vectors[1])


def state_from_assignments(positions: str, velocities: str | None = None) -> JointStateData:
    """A state from ``--positions j1=..,j2=..`` and optional ``--velocities``."""
    pos = parse_assignments(positions, "--positions")
    vel = parse_assignments(velocities, "--velocities") if velocities else {}
    unknown = [n for n in vel if n not in pos]
    if unknown:
        raise ValueError(f"--velocities: joint(s) {', '.join(unknown)} not in --positions")
    names = list(pos)
    return JointStateData(names, np.array([pos[n] for n in names]),
                          np.array([vel.get(n, 0.0) for n in names]))


# ------------------------------------------------------------------ writing
def trajectory_to_dict(traj: Trajectory) -> dict:
    points = []
    for k, t in enumerate(traj.times):
        point = {"time_from_start": float(t)}
        for attr, _, key, _ in FIELDS:
            values = getattr(traj, attr)
            if values is not None:
                point[key] = [float(x) for x in values[k]]
        if traj.contacts is not None:
            c = traj.contacts
            point["contacts"] = [
                {"frame": f, "surface": sf, "state": STATE_NAMES[int(c.state[k, j])],
                 "force": [float(x) for x in c.force[k, j]], "gap": float(c.gap[k, j])}
                for j, (f, sf) in enumerate(c.pairs)]
        points.append(point)
    return {"joint_names": list(traj.joint_names), "points": points}


def to_yaml(doc) -> str:
    """YAML text with lists of numbers inline."""
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)


def trajectory_to_csv(traj: Trajectory) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    header, blocks = ["time"], [traj.times.reshape(-1, 1)]
    for attr, suffix, _, _ in FIELDS:
        values = getattr(traj, attr)
        if values is not None:
            header += [n if attr == "positions" else f"{n}.{suffix}" for n in traj.joint_names]
            blocks.append(values)
    if traj.contacts is not None:
        c = traj.contacts
        for j, (frame, surface) in enumerate(c.pairs):
            header += [f"contact.{frame}.{surface}.{suffix}" for suffix, _, _ in CONTACT_COLUMNS]
            blocks.append(np.column_stack([c.state[:, j], c.force[:, j], c.gap[:, j]]))
    writer.writerow(header)
    for row in np.hstack(blocks):
        writer.writerow([repr(float(x)) for x in row])
    return out.getvalue()


def format_number(value: float) -> str:
    """4 decimals, or 4 significant digits for very large or small magnitudes."""
    if value != 0 and (abs(value) >= 1e5 or abs(value) < 1e-3):
        return f"{value:.4g}"
    return f"{value:.4f}"


def format_table(headers: list[str], rows: list[list], indent: str = "", fmt=format_number) -> str:
    """Plain-text table: columns padded, numbers right-aligned, None as '-'."""
    def cell(value) -> str:
        if value is None:
            return "-"
        if isinstance(value, float):
            return fmt(value)
        return str(value)

    text = [[cell(v) for v in row] for row in rows]
    numeric = [all(isinstance(row[c], (int, float)) or row[c] is None for row in rows)
               for c in range(len(headers))]
    widths = [max([len(headers[c])] + [len(r[c]) for r in text]) for c in range(len(headers))]

    def line(cells) -> str:
        parts = [c.rjust(w) if num else c.ljust(w) for c, w, num in zip(cells, widths, numeric)]
        return (indent + "  ".join(parts)).rstrip()

    return "\n".join([line(headers), line(["-" * w for w in widths])] + [line(r) for r in text])


def trajectory_table(traj: Trajectory, fields: list[str] | None = None) -> str:
    """Table of ``time`` and the chosen fields (default all present), one column per joint."""
    fields = [f for f in (fields or traj.present) if getattr(traj, f) is not None]
    labels = {attr: label for attr, _, _, label in FIELDS}
    headers = ["time"] + [f"{labels[f]}[{n}]" for f in fields for n in traj.joint_names]
    rows = [[float(t)] + [float(x) for f in fields for x in getattr(traj, f)[k]]
            for k, t in enumerate(traj.times)]
    if traj.contacts is not None:
        c = traj.contacts
        for j, (frame, surface) in enumerate(c.pairs):
            headers += [f"contact[{frame}/{surface}]"] + [f"{a}[{frame}/{surface}]"
                                                        for a in ("fx", "fy", "fz")]
            for k, row in enumerate(rows):
                row += [STATE_NAMES[int(c.state[k, j])]] + [float(x) for x in c.force[k, j]]
    return format_table(headers, rows)


def format_matrix(matrix: np.ndarray, row_labels: list[str], col_labels: list[str],
                  indent: str = "  ") -> str:
    """A labelled matrix as a table (values with 6 significant digits)."""
    rows = [[label] + [float(x) for x in row] for label, row in zip(row_labels, matrix)]
    return format_table([""] + list(col_labels), rows, indent, fmt=lambda v: f"{v:.6g}")
