"""The nine muscle groups of a leg (Kaplan & Heegaard 2001, Fig. 3) and the user's EMG CSV files.

A model muscle belongs to a group by its name without the side suffix (``_r``/``_l``): either the
paper's label (``PSOAS``, ``RF``, ``VAS``, ``GMAX``, ``HAMS``, ``BFsh``, ``GAS``, ``SOL``, ``TA``) or the
OpenSim gait10dof18musc name (``iliopsoas``, ``rect_fem``, ``vasti``, ``glut_max``, ``hamstrings``,
``bifemsh``, ``gastroc``, ``soleus``, ``tib_ant``); case does not matter.

EMG CSV (one of two kinds, told apart by the header; ``#`` lines are comments; crank angles in
degrees, 0 = top dead center of that leg's pedal, forward pedaling positive, wrapped to [0, 360))::

    muscle,onset_deg,offset_deg[,source]  one row per burst; offset < onset wraps through 0
    RF,250,60

    muscle,crank_angle_deg,emg[,emg_sd]  a sampled envelope (normalized, activation units)
    VAS,0,0.12

``muscle`` names a group (label or OpenSim name, as above) or a model muscle (``vasti_r``);
``source`` (optional, free text) says where a burst comes from. ``LITERATURE`` is the shipped table
of published on/off angles (pinped/data/emg_onoff_literature.csv, each row with its citation), the
default overlay of ``pinped plot``.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

#: (label, OpenSim name) of the nine groups of one leg, in the order of the paper's Fig. 3
GROUPS = (("PSOAS", "iliopsoas"), ("RF", "rect_fem"), ("VAS", "vasti"), ("GMAX", "glut_max"),
          ("HAMS", "hamstrings"), ("BFsh", "bifemsh"), ("GAS", "gastroc"), ("SOL", "soleus"),
          ("TA", "tib_ant"))
_LOOKUP = {n.lower(): label for label, name in GROUPS for n in (label, name)}
BURSTS = ("muscle", "onset_deg", "offset_deg")
BURSTS_SOURCE = BURSTS + ("source",)
LITERATURE = Path(__file__).resolve().parent.parent / "data" / "emg_onoff_literature.csv"
ENVELOPE = ("muscle", "crank_angle_deg", "emg")
ENVELOPE_SD = ENVELOPE + ("emg_sd",)


def split_side(name: str):
    """('vasti', 'r') for 'vasti_r'; (name, None) without a side suffix."""
    base, sep, side = name.rpartition("_")
    return (base, side) if sep and side in ("r", "l") else (name, None)


def group_label(name: str):
    """The group label of a muscle or group name ('vasti_r' -> 'VAS'), or None."""
    return _LOOKUP.get(split_side(name)[0].lower())


def leg_muscles(names, side="r") -> list:
    """The muscles of one leg as (model name, title) pairs: the nine groups in Fig. 3 order, then
    any other muscle of that side in model order. Muscles without a side suffix count for both."""
    order = {label: k for k, (label, _) in enumerate(GROUPS)}
    mine = [n for n in names if split_side(n)[1] in (side, None)]
    known = sorted((n for n in mine if group_label(n)), key=lambda n: order[group_label(n)])
    return [(n, group_label(n)) for n in known] + [(n, n) for n in mine if not group_label(n)]


@dataclass
class Emg:
    """EMG by group label: ``bursts[label]`` list of (onset, offset) deg; ``envelope[label]``
    (angle_deg (k,), value (k,), sd (k,) or None), sorted by angle."""

    path: str
    bursts: dict = field(default_factory=dict)
    envelope: dict = field(default_factory=dict)

    def labels(self) -> set:
        return set(self.bursts) | set(self.envelope)


def _number(text, where, what, nonneg=False):
    try:
        x = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{where}: {what} '{text}' is not a number") from None
    if not np.isfinite(x) or (nonneg and x < 0):
        raise InputError(f"{where}: {what} '{text}': expected a finite{' non-negative' if nonneg else ''} number")
    return x


def only(emg: Emg, labels) -> Emg:
    """The part of ``emg`` for the group labels ``labels``."""
    keep = set(labels)
    return Emg(emg.path, {k: v for k, v in emg.bursts.items() if k in keep},
               {k: v for k, v in emg.envelope.items() if k in keep})


def read_emg(path) -> Emg:
    """Read and validate an EMG CSV (format in the module docstring); InputError on any problem."""
    p = Path(path)
    from ..io.read import read_text

    text = read_text(p, "EMG file")
    rows = [(k, r) for k, r in enumerate(csv.reader(text.splitlines()), start=1)
            if r and not r[0].lstrip().startswith("#") and any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{p}: empty EMG file; expected a header {','.join(BURSTS)} or {','.join(ENVELOPE)}[,emg_sd]")
    head = tuple(c.strip() for c in rows[0][1])
    if head not in (BURSTS, BURSTS_SOURCE, ENVELOPE, ENVELOPE_SD):
        raise InputError(f"{p}: line {rows[0][0]}: header '{','.join(head)}', expected "
                         f"'{','.join(BURSTS)}[,source]' or '{','.join(ENVELOPE)}[,emg_sd]'")
    emg = Emg(str(p))
    samples = {}
    for k, r in rows[1:]:
        where = f"{p}: line {k}"
        if len(r) != len(head):
            raise InputError(f"{where}: {len(r)} fields, expected {len(head)} ({','.join(head)})")
        label = group_label(r[0].strip())
        if label is None:
            raise InputError(f"{where}: muscle '{r[0].strip()}' is none of the nine groups "
                             f"({', '.join(g[0] for g in GROUPS)} or their OpenSim names)")
        if head in (BURSTS, BURSTS_SOURCE):
            on, off = (_number(r[i], where, head[i]) % 360.0 for i in (1, 2))
            emg.bursts.setdefault(label, []).append((on, off))
        else:
            vals = [_number(r[1], where, head[1]) % 360.0, _number(r[2], where, head[2])]
            if head == ENVELOPE_SD:
                vals.append(_number(r[3], where, head[3], nonneg=True))
            samples.setdefault(label, []).append(vals)
    if head not in (BURSTS, BURSTS_SOURCE):
        for label, vals in samples.items():
            a = np.array(sorted(vals))
            emg.envelope[label] = (a[:, 0], a[:, 1], a[:, 2] if a.shape[1] == 3 else None)
    if not emg.labels():
        raise InputError(f"{p}: the EMG file has a header but no data rows")
    return emg


def burst_agreement(angle_deg, activation, bursts, step=1.0):
    """How an activation pattern sits in published EMG bursts: (share, peak_deg), the share of the
    activation's integral over one revolution that falls inside the union of ``bursts``
    [(onset, offset) deg, offset < onset wrapping through 0], and the crank angle (deg, [0, 360)) of
    its peak. ``angle_deg`` (k,) crank angles of one revolution (the last node, a repeat of the first
    one revolution on, left out by the caller), ``activation`` (k,); evaluated on a ``step``-deg grid
    by periodic linear interpolation."""
    grid = np.arange(0.0, 360.0, step)
    a = np.interp(grid, np.mod(np.asarray(angle_deg, float), 360.0), np.asarray(activation, float), period=360.0)
    inside = np.zeros(grid.shape, bool)
    for on, off in bursts:
        inside |= ((grid >= on) & (grid <= off)) if on <= off else ((grid >= on) | (grid <= off))
    total = float(a.sum())
    return (float(a[inside].sum()) / total if total > 0 else float("nan")), float(grid[int(np.argmax(a))])
