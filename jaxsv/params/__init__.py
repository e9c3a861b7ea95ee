"""Parameter files: TOML with a unit and a source for every value, and their loader.

A file has a ``[meta]`` table (``family``, ``name``, ``description``, optionally ``base``: a
built-in set or file whose entries this one overrides) and one table per section of the
family's parameter set; every entry is ``key = { value = ..., unit = "...", source =
"..." }``. Units may be any unit :mod:`jaxsv.units` knows of the right quantity (``mm``, ``psi``,
``degC``): they are converted to SI on loading. The ``[fluid]`` table may start from a preset
(``preset = "MIL-H-5606"``) and override single coefficients.

Loading checks everything and says exactly what is wrong, with file, section and key: an
unknown section or name (with the closest valid names), a missing value, a unit of the wrong
quantity, a value outside its physical range.

Built-in sets (:func:`available`): ``moog31`` (seed 000, 3000 psi) and ``seed001_bench``
(seed 001 rig, 18.6 MPa, ISO VG 32 at 32 C).
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import tomllib
import typing
from importlib import resources
from pathlib import Path

import numpy as np

from .. import parameters as P
from .. import units
from ..fluids import FLUIDS, Fluid

__all__ = ["load_params", "read_param_file", "save_params", "available", "ParamFile", "family_class"]


def family_class(family: str):
    """The parameter-set class of a registered valve family (:func:`jaxsv.family.get_family`)."""
    from ..family import FamilyError, get_family

    try:
        return get_family(family).params_type
    except FamilyError as e:
        raise P.ParameterError(str(e)) from None


def available() -> list[str]:
    """Names of the built-in parameter sets."""
    return sorted(p.name[:-5] for p in resources.files(__package__).joinpath("data").iterdir() if p.name.endswith(".toml"))


@dataclasses.dataclass(frozen=True)
class ParamFile:
    """A loaded parameter file: the parameter set, and per dotted name the source note."""

    params: typing.Any
    sources: dict
    meta: dict
    path: str


def _locate(name_or_path) -> tuple[str, str]:
    s = os.fspath(name_or_path)
    if s in available():
        ref = resources.files(__package__).joinpath("data", s + ".toml")
        return ref.read_text(), f"<built-in {s}>"
    p = Path(s)
    if not p.exists():
        raise P.ParameterError(f"no parameter file {s!r} (and no built-in set of that name; built-ins are {available()})")
    try:
        return p.read_text(), str(p)
    except OSError as e:
        raise P.ParameterError(f"{s}: cannot read ({e.strerror})") from None


def _section_classes(cls) -> dict:
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if not f.metadata.get("static", False) and f.name != "name"}


def _entry(where: str, key: str, raw, field: dataclasses.Field):
    want = field.metadata["unit"]
    if isinstance(raw, dict):
        unknown = set(raw) - {"value", "unit", "source"}
        if unknown or "value" not in raw or "unit" not in raw:
            raise P.ParameterError(f"{where}.{key}: write {{ value = ..., unit = \"{want}\", source = \"...\" }}, got keys {sorted(raw)}")
        value, unit, source = raw["value"], raw["unit"], raw.get("source", "")
    else:
        raise P.ParameterError(f"{where}.{key}: give a value with its unit, e.g. {key} = {{ value = {raw!r}, unit = \"{want}\" }}")
    if isinstance(value, bool) or not isinstance(value, (int, float, list)):
        raise P.ParameterError(f"{where}.{key}: value {value!r} is not a number")
    try:
        si = units.to_si(np.asarray(value, dtype=float), unit, expect=want)
    except units.UnitError as e:
        raise P.ParameterError(f"{where}.{key}: {e}") from None
    lo, hi = field.metadata["bounds"]
    if not np.all(np.isfinite(si)):
        raise P.ParameterError(f"{where}.{key}: value {value!r} is not finite")
    if np.any(si < lo) or np.any(si > hi):
        shown = float(si) if np.ndim(si) == 0 else si
        raise P.ParameterError(
            f"{where}.{key} = {value!r} {unit} ({shown:g} {want}) is outside its physical range "
            f"[{lo:g}, {hi:g}] {want}: {field.metadata['doc']}"
        )
    return float(si) if np.ndim(si) == 0 else si, source


def _build_section(cls, table: dict, where: str, sources: dict, prefix: str):
    fields = {f.name: f for f in dataclasses.fields(cls) if "unit" in f.metadata}
    kwargs = {}
    base = None
    table = dict(table)
    if cls is Fluid and "preset" in table:
        preset = table.pop("preset")
        if preset not in FLUIDS:
            raise P.ParameterError(f"{where}.preset: unknown fluid {preset!r}; presets are {sorted(FLUIDS)}")
        base = FLUIDS[preset]()
        kwargs["name"] = base.name
        sources.update({f"{prefix}{n}": f"preset {preset}" for n in fields})
    if cls is Fluid and isinstance(table.get("name"), str):
        kwargs["name"] = table.pop("name")
    for key, raw in table.items():
        if key not in fields:
            close = difflib.get_close_matches(key, list(fields), n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(close)}?" if close else f"; names are {sorted(fields)}"
            raise P.ParameterError(f"{where}: unknown parameter {key!r}{hint}")
        kwargs[key], sources[f"{prefix}{key}"] = _entry(where, key, raw, fields[key])
    if base is not None:
        for n in fields:
            kwargs.setdefault(n, getattr(base, n))
    missing = [n for n, f in fields.items() if n not in kwargs and f.default is dataclasses.MISSING]
    if missing:
        raise P.ParameterError(f"{where}: missing {', '.join(missing)}")
    try:
        return cls(**kwargs)
    except P.ParameterError as e:
        raise P.ParameterError(f"{where}: {e}") from None


def read_param_file(name_or_path) -> ParamFile:
    """Load a built-in set by name, or a TOML file by path, with its sources and metadata."""
    P.require_x64()
    text, label = _locate(name_or_path)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise P.ParameterError(f"{label}: not valid TOML ({e})") from None
    meta = doc.pop("meta", None)
    if isinstance(meta, dict) and "base" in meta:
        doc, meta = _merge_base(doc, meta, label)
    if not isinstance(meta, dict) or "family" not in meta:
        raise P.ParameterError(f"{label}: needs a [meta] table with family = \"...\" (a registered valve family) and name, description")
    cls = family_class(meta["family"])
    sections = _section_classes(cls)
    unknown = [s for s in doc if s not in sections]
    if unknown:
        close = {s: difflib.get_close_matches(s, list(sections), n=1) for s in unknown}
        hint = "; ".join(f"{s!r} (did you mean {c[0]!r}?)" if c else repr(s) for s, c in close.items())
        raise P.ParameterError(f"{label}: unknown section {hint}; sections are {list(sections)}")
    missing = [s for s in sections if s not in doc]
    if missing:
        raise P.ParameterError(f"{label}: missing section(s) {missing}")
    sources: dict = {}
    built = {s: _build_section(sec_cls, doc[s], f"{label} [{s}]", sources, f"{s}.") for s, sec_cls in sections.items()}
    params = cls(**built, name=str(meta.get("name", Path(label).stem)))
    return ParamFile(params, sources, meta, label)


def _merge_base(doc: dict, meta: dict, label: str, depth: int = 0):
    """Start from the file named by ``meta.base`` (a built-in name or a path) and let this
    file's entries replace the base's, key by key."""
    if depth > 8:
        raise P.ParameterError(f"{label}: [meta] base chain too deep (a cycle?)")
    base_text, base_label = _locate(meta["base"])
    base = tomllib.loads(base_text)
    base_meta = base.pop("meta", {})
    if "base" in base_meta:
        base, base_meta = _merge_base(base, base_meta, base_label, depth + 1)
    merged = {sec: dict(tab) for sec, tab in base.items()}
    for sec, tab in doc.items():
        if sec not in merged:
            merged[sec] = dict(tab)
            continue
        if "preset" in tab:  # a new fluid preset replaces the base's fluid entirely
            merged[sec] = {}
        merged[sec].update(tab)
    out_meta = {**{k: v for k, v in base_meta.items() if k != "base"}, **{k: v for k, v in meta.items() if k != "base"}}
    out_meta["base"] = meta["base"]
    return merged, out_meta


def load_params(name_or_path):
    """The parameter set of a built-in name (see :func:`available`) or a TOML file path."""
    return read_param_file(name_or_path).params


def _toml_value(v) -> str:
    arr = np.asarray(v)
    if arr.ndim == 0:
        x = float(arr)
        return repr(x) if math.isfinite(x) else ("inf" if x > 0 else "-inf")
    return "[" + ", ".join(repr(float(x)) for x in arr.ravel()) + "]"


def save_params(params, path, *, sources: dict | None = None, description: str = "", overwrite: bool = False) -> Path:
    """Write ``params`` as a parameter file in SI units.

    ``sources`` maps dotted names to a source note (e.g. ``"fitted: +-1.2 % (1 sigma)"``).
    An existing file is never replaced unless ``overwrite=True``.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; refusing to overwrite it (pass overwrite=True to replace it)")
    sources = sources or {}
    lines = [
        "[meta]",
        f'family = "{params.family}"',
        f'name = "{params.name}"',
        f"description = {_quote(description)}",
        "",
    ]
    current = None
    for item in P.table(params):
        section, key = item.name.split(".", 1)
        if section != current:
            lines += ["", f"[{section}]"]
            if section == "fluid":
                lines.append(f"name = {_quote(params.fluid.name)}")
            current = section
        src = sources.get(item.name, "")
        lines.append(f"{key} = {{ value = {_toml_value(item.value)}, unit = {_quote(item.unit)}, source = {_quote(src)} }}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _quote(s: str) -> str:
    return '"' + str(s).replace("\\", "\\\\").replace('"', '\\"') + '"'
