"""A programme file: a study's sweeps, figures and claims, parsed and checked once.

The file is JSON (``programmes/study.json`` is the seed study's). Every
later step (submitting, collecting, drawing, judging) takes the ``Programme``
this module returns and never looks at the raw file again, so a bad key is
reported here, by its path (``figures[3].y: unknown quantity 'k_fnal'``),
before anything is sent to a server.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import dataclass, field
from typing import Any, Dict, List, Optional, Sequence, Union

from .. import _values
from ..errors import UsageError

# Cycle-row quantities (the server's cycles table plus the worker's cycle row).
CYCLE_QUANTITIES = {
    "mu_m": "mu_M", "mu_m_c0": "mu_M (c = 0)", "cohesion_mpa": "c [MPa]", "k_final_mpa": "K_final [MPa]",
    "k0_mpa": "K0 [MPa]", "a_mpa": "a [MPa]", "alpha": "alpha", "sigma0_mpa": "sigma0 [MPa]",
    "coordination": "Z", "porosity": "porosity", "entropy": "S",
}
# State-row quantities (the server's states table, plus grains from the state row).
STATE_QUANTITIES = {
    "eps_yy": "eps_yy", "sigma_yy_mpa": "sigma_yy [MPa]", "sigma_xx_mpa": "sigma_xx [MPa]",
    "coordination": "Z", "coordination_no_rattlers": "Z (no rattlers)", "porosity": "porosity",
    "entropy": "S", "mean_overlap": "mean xi/(Ri+Rj)", "max_overlap": "max xi/(Ri+Rj)", "grains": "grains in the box (sample and pistons)",
}
AXES = {"mu": "mu", "polydispersity": "delta", "angularity": "beta"}
WHERE_KEYS = {"mu", "polydispersity", "angularity", "rotation", "seed"}

FIGURE_KINDS = {
    # kind: (required keys, optional keys)
    "axis": ({"x"}, {"y", "series", "where", "sweep", "diagonal", "study"}),
    "k_curve": ({"where", "cycles"}, {"series", "sweep", "study"}),
    "mohr": ({"where", "cycles"}, {"sweep", "study"}),
    "phi_min": ({"cycles"}, {"where", "sweep", "study"}),
    "angles": ({"mu"}, {"where", "sweep", "study"}),
    "states": ({"y", "series", "values"}, {"where", "sweep", "study"}),
    "theory": ({"cycle"}, {"where", "sweep", "study", "phi_min_by_mu"}),
    "overlaps": ({"series"}, {"where", "sweep", "study"}),
    "packing": ({"where", "snapshot"}, {"sweep", "study"}),
    "sensitivity": ({"reference"}, {"analyses", "analyses_what", "study"}),
    "per_cycle": ({"y", "series"}, {"where", "sweep", "study"}),
}
CLAIM_KINDS = {
    "value": ({"quantity", "stated"}, {"where", "sweep", "cycle", "state", "over", "tolerance", "max_variation",
                                       "scales_with_box"}),
    "slope": ({"quantity", "x", "sign"}, {"where", "sweep", "cycle"}),
    "above_x": ({"quantity", "x"}, {"where", "sweep", "cycle"}),
    "saturates": ({"quantity", "x"}, {"where", "sweep", "cycle"}),
    "phi_min": ({"stated_by_mu", "cycle"}, {"where", "sweep"}),
    "first_loading_change": ({"quantity", "sign"}, {"where", "sweep"}),
    "theory": ({"cycle"}, {"where", "sweep", "tolerance", "phi_min_by_mu"}),
    "overlap_quantile": ({"quantile", "stated"}, {"where", "sweep"}),
    "match": ({"quantity", "a", "b"}, {"cycle"}),
    "drift": ({"quantity", "stated"}, {"where", "sweep"}),
}
COMMON_KEYS = {"id", "kind", "title", "text", "source"}

Cycle = Union[int, str]  # a cycle number, or "last"


def _fail(path: str, msg: str):
    raise UsageError(f"{path}: {msg}")


def _number(path: str, v, lo=-math.inf, hi=math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v) or not lo <= v <= hi:
        _fail(path, f"{v!r} is not a number in [{lo:g}, {hi:g}]")
    return float(v)


def _text(path: str, v, required=True) -> str:
    if v is None and not required:
        return ""
    if not isinstance(v, str) or (required and not v.strip()):
        _fail(path, f"{v!r} is not a non-empty text")
    return v


def _cycle(path: str, v, allow_all=False) -> Cycle:
    if v == "last" or (allow_all and v == "all"):
        return v
    if isinstance(v, bool) or not isinstance(v, numbers.Integral) or v < 1:
        _fail(path, f"{v!r} is not a cycle: a number >= 1 or \"last\"" + (" or \"all\"" if allow_all else ""))
    return int(v)


def _where(path: str, v) -> Dict[str, Any]:
    if v is None:
        return {}
    if not isinstance(v, dict):
        _fail(path, "must be an object of job parameters")
    out = {}
    for k, x in v.items():
        if k not in WHERE_KEYS:
            _fail(f"{path}.{k}", f"unknown job parameter (one of {', '.join(sorted(WHERE_KEYS))})")
        if k == "rotation":
            if not isinstance(x, bool):
                _fail(f"{path}.{k}", f"{x!r} is not true or false")
            out[k] = x
        elif k == "seed":
            if isinstance(x, bool) or not isinstance(x, numbers.Integral) or x < 1:
                _fail(f"{path}.{k}", f"{x!r} is not a seed (an integer >= 1)")
            out[k] = int(x)
        else:
            out[k] = _number(f"{path}.{k}", x, 0, 10)
    return out


def _keys(path: str, obj: dict, required: set, optional: set) -> None:
    for k in required:
        if k not in obj:
            _fail(f"{path}.{k}", "missing")
    for k in obj:
        if k not in required | optional | COMMON_KEYS:
            _fail(f"{path}.{k}", f"unknown key for kind {obj.get('kind')!r} "
                  f"(allowed: {', '.join(sorted(required | optional | COMMON_KEYS))})")


@dataclass
class SweepDef:
    id: str
    what: str
    mu: List[float]
    delta: List[float]
    angularity: List[float]
    rotation: List[bool]
    seeds: int
    first_seed: int = 1
    scene: Dict[str, Any] = field(default_factory=dict)

    @property
    def jobs(self) -> int:
        return len(self.mu) * len(self.delta) * len(self.angularity) * len(self.rotation) * self.seeds


@dataclass
class Series:
    label: str
    where: Dict[str, Any]
    cycle: Cycle
    sweep: str
    y: str


@dataclass
class _Entry:
    """What figures and claims share: which jobs they read, and their checked keys."""
    id: str
    kind: str
    sweep: str
    where: Dict[str, Any]
    raw: Dict[str, Any]              # the kind's own keys, checked

    def get(self, key, default=None):
        return self.raw.get(key, default)


@dataclass
class FigureDef(_Entry):
    title: str = ""
    series: List[Series] = field(default_factory=list)


@dataclass
class ClaimDef(_Entry):
    source: str = ""
    text: str = ""
    explained: str = ""   # where a difference from the study is explained (a doc and its section)


@dataclass
class Programme:
    name: str
    title: str
    box: float                        # W in Rmax this programme runs at
    aspect: float                     # H / W
    study_box: float                  # W of the study's runs
    base: Dict[str, Any]
    sweeps: List[SweepDef]
    figures: List[FigureDef]
    claims: List[ClaimDef]
    path: str = ""

    def sweep(self, sid: str) -> SweepDef:
        for s in self.sweeps:
            if s.id == sid:
                return s
        raise KeyError(sid)

    def scene(self, s: SweepDef) -> Dict[str, Any]:
        """The base scene keys a sweep is submitted with (box, base, the sweep's own)."""
        sc = dict(self.base)
        sc.update(s.scene)
        sc["width_rmax"] = _plain(self.box)
        sc["height_rmax"] = _plain(self.box * self.aspect)
        return sc

    @property
    def jobs(self) -> int:
        return sum(s.jobs for s in self.sweeps)


def _plain(v: float):
    return int(v) if float(v).is_integer() else v


def _axis(path: str, v, default: Sequence[float]) -> List[float]:
    if v is None:
        return list(default)
    try:
        return _values.axis(path, v)
    except UsageError as e:
        _fail(path, str(e))


def _parse_sweep(path: str, d) -> SweepDef:
    if not isinstance(d, dict):
        _fail(path, "must be an object")
    allowed = {"id", "what", "mu", "delta", "angularity", "rotation", "seeds", "first_seed", "scene"}
    for k in d:
        if k not in allowed:
            _fail(f"{path}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")
    sid = _text(f"{path}.id", d.get("id"))
    rot = d.get("rotation", "off")
    try:
        rotation = _values.rotation(rot)
    except UsageError as e:
        _fail(f"{path}.rotation", str(e))
    seeds = d.get("seeds", 1)
    if isinstance(seeds, bool) or not isinstance(seeds, numbers.Integral) or not 1 <= seeds <= 1000:
        _fail(f"{path}.seeds", f"{seeds!r} is not a count in [1, 1000]")
    first = d.get("first_seed", 1)
    if isinstance(first, bool) or not isinstance(first, numbers.Integral) or first < 1:
        _fail(f"{path}.first_seed", f"{first!r} is not a seed >= 1")
    scene = d.get("scene", {})
    if not isinstance(scene, dict):
        _fail(f"{path}.scene", "must be an object of scene keys")
    for k in ("width_rmax", "height_rmax"):
        if k in scene:
            _fail(f"{path}.scene.{k}", "the box comes from the programme's box (--box), not from a sweep")
    return SweepDef(id=sid, what=_text(f"{path}.what", d.get("what"), required=False),
                    mu=_axis(f"{path}.mu", d.get("mu"), []), delta=_axis(f"{path}.delta", d.get("delta"), []),
                    angularity=_axis(f"{path}.angularity", d.get("angularity"), [0.0]),
                    rotation=[bool(r) for r in rotation], seeds=int(seeds), first_seed=int(first), scene=dict(scene))


def _quantity(path: str, q, table: Dict[str, str]) -> str:
    if q not in table:
        _fail(path, f"unknown quantity {q!r} (one of {', '.join(sorted(table))})")
    return q


def _parse_series(path: str, fig: dict, sweep: str, sweeps: Dict[str, SweepDef]) -> List[Series]:
    kind = fig["kind"]
    s = fig.get("series")
    y = fig.get("y")
    if kind not in ("axis", "per_cycle"):
        return []
    if y is not None:
        _quantity(f"{path}.y", y, CYCLE_QUANTITIES)
    if s == "cycles":
        if y is None:
            _fail(f"{path}.y", "missing (series \"cycles\" draws one quantity)")
        _quantity(f"{path}.y", y, CYCLE_QUANTITIES)
        return []  # expanded at collection time: one series per cycle the jobs have
    if not isinstance(s, list) or not s:
        _fail(f"{path}.series", "must be a non-empty list of series or \"cycles\"")
    out = []
    for i, e in enumerate(s):
        p = f"{path}.series[{i}]"
        if not isinstance(e, dict):
            _fail(p, "must be an object")
        for k in e:
            if k not in {"label", "where", "cycle", "sweep", "y"}:
                _fail(f"{p}.{k}", "unknown key (allowed: label, where, cycle, sweep, y)")
        sw = e.get("sweep", sweep)
        if sw not in sweeps:
            _fail(f"{p}.sweep", f"{sw!r} is not a sweep of this programme ({', '.join(sweeps)})")
        yy = e.get("y", y)
        if yy is None:
            _fail(f"{p}.y", "missing (neither the series nor the figure names a quantity)")
        out.append(Series(label=_text(f"{p}.label", e.get("label")), where=_where(f"{p}.where", e.get("where")),
                          cycle=_cycle(f"{p}.cycle", e.get("cycle", "last")), sweep=sw,
                          y=_quantity(f"{p}.y", yy, CYCLE_QUANTITIES)))
    return out


def _parse_figure(path: str, d, sweeps: Dict[str, SweepDef]) -> FigureDef:
    if not isinstance(d, dict):
        _fail(path, "must be an object")
    kind = d.get("kind")
    if kind not in FIGURE_KINDS:
        _fail(f"{path}.kind", f"{kind!r} is not a figure kind (one of {', '.join(sorted(FIGURE_KINDS))})")
    req, opt = FIGURE_KINDS[kind]
    _keys(path, d, req, opt)
    fid = _text(f"{path}.id", d.get("id"))
    sweep = d.get("sweep")
    if kind == "sensitivity":
        from .sensitivity import ANALYSES
        if d["reference"] not in sweeps:
            _fail(f"{path}.reference", f"{d['reference']!r} is not a sweep of this programme ({', '.join(sweeps)})")
        for i, a in enumerate(d.get("analyses", [])):
            if a not in ANALYSES:
                _fail(f"{path}.analyses[{i}]", f"{a!r} is not an analysis (one of {', '.join(sorted(ANALYSES))})")
        sweep = d["reference"]
    if sweep is None and kind != "axis":
        _fail(f"{path}.sweep", "missing")
    if sweep is not None and sweep not in sweeps:
        _fail(f"{path}.sweep", f"{sweep!r} is not a sweep of this programme ({', '.join(sweeps)})")
    if kind == "per_cycle" and not isinstance(d.get("series"), list):
        _fail(f"{path}.series", "must be a non-empty list of series")
    if kind == "axis":
        if d["x"] not in AXES:
            _fail(f"{path}.x", f"{d['x']!r} is not an axis (one of {', '.join(AXES)})")
        if sweep is None and not all(isinstance(e, dict) and "sweep" in e for e in (d.get("series") or [])
                                     if isinstance(d.get("series"), list)):
            _fail(f"{path}.sweep", "missing (and not every series names its sweep)")
    if kind == "states":
        _quantity(f"{path}.y", d["y"], STATE_QUANTITIES)
        if d["series"] not in AXES:
            _fail(f"{path}.series", f"{d['series']!r} is not an axis (one of {', '.join(AXES)})")
        [_number(f"{path}.values[{i}]", v, 0, 10) for i, v in enumerate(d["values"])]
    if kind in ("k_curve", "mohr", "phi_min"):
        cyc = d["cycles"]
        if isinstance(cyc, list):
            [_cycle(f"{path}.cycles[{i}]", c) for i, c in enumerate(cyc)]
        else:
            _cycle(f"{path}.cycles", cyc, allow_all=True)
    if kind == "k_curve" and d.get("series") not in (None, "mu", "polydispersity", "angularity"):
        _fail(f"{path}.series", f"{d.get('series')!r} is not an axis")
    if kind == "theory":
        _cycle(f"{path}.cycle", d["cycle"])
    if kind == "overlaps" and d["series"] not in AXES:
        _fail(f"{path}.series", f"{d['series']!r} is not an axis (one of {', '.join(AXES)})")
    if kind == "packing" and d["snapshot"] not in ("start", "final_load", "end"):
        _fail(f"{path}.snapshot", f"{d['snapshot']!r} is not start, final_load or end")
    if kind == "angles":
        [_number(f"{path}.mu[{i}]", v, 0, 10) for i, v in enumerate(d["mu"])]
    return FigureDef(id=fid, kind=kind, title=_text(f"{path}.title", d.get("title", fid)), sweep=sweep or "",
                     where=_where(f"{path}.where", d.get("where")), raw=d,
                     series=_parse_series(path, d, sweep, sweeps))


def _parse_claim(path: str, d, sweeps: Dict[str, SweepDef]) -> ClaimDef:
    if not isinstance(d, dict):
        _fail(path, "must be an object")
    kind = d.get("kind")
    if kind not in CLAIM_KINDS:
        _fail(f"{path}.kind", f"{kind!r} is not a claim kind (one of {', '.join(sorted(CLAIM_KINDS))})")
    req, opt = CLAIM_KINDS[kind]
    # Every claim may say where a difference from the study is explained.
    _keys(path, d, req, opt | {"explained"})
    sweep = d.get("sweep", "")
    if kind == "match":
        for side in ("a", "b"):
            e = d[side]
            if not isinstance(e, dict) or e.get("sweep") not in sweeps:
                _fail(f"{path}.{side}.sweep", "must name a sweep of this programme")
            _where(f"{path}.{side}.where", e.get("where"))
    elif sweep not in sweeps:
        _fail(f"{path}.sweep", f"{sweep!r} is not a sweep of this programme ({', '.join(sweeps)})")
    if "quantity" in d:
        table = STATE_QUANTITIES if "state" in d else CYCLE_QUANTITIES
        _quantity(f"{path}.quantity", d["quantity"], table)
    if "state" in d and d["state"] not in ("start", "final_load"):
        _fail(f"{path}.state", f"{d['state']!r} is not start or final_load")
    if "cycle" in d:
        _cycle(f"{path}.cycle", d["cycle"])
    if "x" in d and d["x"] not in AXES:
        _fail(f"{path}.x", f"{d['x']!r} is not an axis (one of {', '.join(AXES)})")
    if "over" in d and d["over"] not in AXES:
        _fail(f"{path}.over", f"{d['over']!r} is not an axis (one of {', '.join(AXES)})")
    if "sign" in d and d["sign"] not in (-1, 0, 1):
        _fail(f"{path}.sign", f"{d['sign']!r} is not -1, 0 or 1")
    for k in ("stated", "tolerance", "max_variation", "quantile", "scales_with_box"):
        if k in d:
            _number(f"{path}.{k}", d[k])
    if kind == "phi_min":
        sb = d["stated_by_mu"]
        if not isinstance(sb, dict) or not sb:
            _fail(f"{path}.stated_by_mu", "must be an object {\"mu\": degrees}")
        for k, v in sb.items():
            if _values.parse_double(k) is None:
                _fail(f"{path}.stated_by_mu", f"key {k!r} is not a mu value")
            _number(f"{path}.stated_by_mu.{k}", v, -90, 90)
    return ClaimDef(id=_text(f"{path}.id", d.get("id")), kind=kind, source=_text(f"{path}.source", d.get("source")),
                    text=_text(f"{path}.text", d.get("text")), sweep=sweep, where=_where(f"{path}.where", d.get("where")),
                    explained=_text(f"{path}.explained", d["explained"]) if "explained" in d else "", raw=d)


def parse(doc, box: Optional[float] = None, path: str = "") -> Programme:
    """A Programme from a parsed JSON document, run at box width ``box`` Rmax
    (None: the file's ``box.default``). Raises UsageError naming the bad key."""
    if not isinstance(doc, dict):
        _fail("programme", "must be a JSON object")
    allowed = {"name", "title", "box", "base", "sweeps", "figures", "claims"}
    for k in doc:
        if k not in allowed:
            _fail(k, f"unknown key (allowed: {', '.join(sorted(allowed))})")
    b = doc.get("box", {})
    if not isinstance(b, dict):
        _fail("box", "must be an object {default, aspect, study}")
    default_box = _number("box.default", b.get("default", 50), 4, 10000)
    aspect = _number("box.aspect", b.get("aspect", 2.0), 0.1, 100)
    study_box = _number("box.study", b.get("study", 100), 4, 10000)
    if box is not None:
        box = _number("--box", box, 4, 10000)
    base = doc.get("base", {})
    if not isinstance(base, dict):
        _fail("base", "must be an object of scene keys")
    for k in ("width_rmax", "height_rmax", "seed"):
        if k in base:
            _fail(f"base.{k}", "set by the programme (box) or the sweep (seeds), not by the base scene")
    raw_sweeps = doc.get("sweeps")
    if not isinstance(raw_sweeps, list) or not raw_sweeps:
        _fail("sweeps", "must be a non-empty list")
    sweeps = [_parse_sweep(f"sweeps[{i}]", d) for i, d in enumerate(raw_sweeps)]
    by_id: Dict[str, SweepDef] = {}
    for i, s in enumerate(sweeps):
        if s.id in by_id:
            _fail(f"sweeps[{i}].id", f"{s.id!r} is used twice")
        if not s.mu and "mu" not in base:
            _fail(f"sweeps[{i}].mu", "missing (and the base scene has no mu)")
        if not s.delta:
            if "polydispersity" not in base:
                _fail(f"sweeps[{i}].delta", "missing (and the base scene has no polydispersity)")
            s.delta = [float(base["polydispersity"])]
        if not s.mu:
            s.mu = [float(base["mu"])]
        by_id[s.id] = s
    figs = doc.get("figures", [])
    claims = doc.get("claims", [])
    if not isinstance(figs, list):
        _fail("figures", "must be a list")
    if not isinstance(claims, list):
        _fail("claims", "must be a list")
    figures = [_parse_figure(f"figures[{i}]", d, by_id) for i, d in enumerate(figs)]
    claim_defs = [_parse_claim(f"claims[{i}]", d, by_id) for i, d in enumerate(claims)]
    for what, items in (("figures", figures), ("claims", claim_defs)):
        seen = set()
        for i, x in enumerate(items):
            if x.id in seen:
                _fail(f"{what}[{i}].id", f"{x.id!r} is used twice")
            seen.add(x.id)
    return Programme(name=_text("name", doc.get("name")), title=_text("title", doc.get("title", ""), required=False),
                     box=box if box is not None else default_box, aspect=aspect, study_box=study_box,
                     base=dict(base), sweeps=sweeps, figures=figures, claims=claim_defs, path=path)


def load(path: str, box: Optional[float] = None) -> Programme:
    """Reads and checks a programme file (JSON)."""
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as e:
        raise UsageError(f"{path}: cannot read the programme file: {e.strerror}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as e:
        raise UsageError(f"{path}:{e.lineno}:{e.colno}: not valid JSON: {e.msg}") from None
    return parse(doc, box=box, path=path)
