"""Load scenario TOML files, apply ``--set KEY=VALUE`` overrides, validate.

Every failure raises :class:`ScenarioError` with one line naming the key and
what it accepts; nothing here prints or exits.
"""

from __future__ import annotations

import dataclasses
import tomllib
import warnings
from collections.abc import Collection, Iterable, Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from ..dynamics.presets import PRESETS
from .consistency import check_consistency
from .model import FREE_TABLES, Scenario
from .rules import RULES, ScenarioError, did_you_mean
from .start import fit_start
from .unused import UnusedSetting, check_unused

SECTIONS = {f.name for f in dataclasses.fields(Scenario)
            if dataclasses.is_dataclass(f.default_factory)}


def scenario_dir() -> Path:
    """Folder of the built-in scenarios: the wheel's copy, else the repository's."""
    packaged = resources.files("skyflock") / "_scenarios"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[3] / "scenarios"


def builtin_scenarios() -> dict[str, Path]:
    """Name -> path of every built-in scenario file."""
    d = scenario_dir()
    return {p.stem: p for p in sorted(d.glob("*.toml"))} if d.is_dir() else {}


def describe_builtin() -> list[tuple[str, str]]:
    """(name, one-line description) of every built-in scenario."""
    out = []
    for name, path in builtin_scenarios().items():
        try:
            desc = load(path).description
        except ScenarioError as exc:  # a broken file is listed, not fatal
            desc = f"(invalid: {exc})"
        out.append((name, desc))
    return out


def resolve(source: str | Path) -> Path:
    """A built-in name or a path to a TOML file."""
    p = Path(source)
    known = builtin_scenarios()
    names = ", ".join(known) or "none installed"
    if p.is_dir():
        raise ScenarioError(f"scenario: {str(source)!r} is a directory; expected a TOML file or "
                            f"a built-in name (built-in: {names})")
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise ScenarioError(f"scenario: no such file {str(source)!r}")
        return p
    if str(source) in known:
        return known[str(source)]
    hint = did_you_mean(str(source), known)
    raise ScenarioError(f"scenario: unknown name {str(source)!r}{hint} (built-in: {names})")


def load(source: str | Path, overrides: Iterable[str] | str = (),
         mode: str | None = None) -> Scenario:
    """Read a scenario (name or path), apply overrides, validate; ``mode`` ("run" or
    "distributed", see ``scenarios.unused``): also refuse keys that would do nothing there."""
    if isinstance(overrides, str):  # one override, not its characters
        overrides = [overrides]
    return from_dict(read_document(source), overrides, mode)


def read_document(source: str | Path) -> dict[str, Any]:
    """The parsed TOML of a scenario (name or path), named after its file unless it says."""
    path = resolve(source)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path.name}: not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path.name}: cannot be read ({exc})") from None
    doc.setdefault("name", path.stem)
    return doc


def parse_override(item: str) -> tuple[str, Any]:
    """'formation.radius=4' -> ('formation.radius', 4.0); values are TOML, or bare strings."""
    if "=" not in item:
        raise ScenarioError(f"--set {item!r}: expected KEY=VALUE")
    key, raw = (s.strip() for s in item.split("=", 1))
    if not key:
        raise ScenarioError(f"--set {item!r}: empty key")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def from_dict(doc: Mapping[str, Any], overrides: Iterable[str] = (),
              mode: str | None = None) -> Scenario:
    """Build a validated scenario from a parsed document plus override strings (``mode``:
    see :func:`load`)."""
    flat = _flatten(doc)
    overridden: set[str] = set()
    for item in overrides:
        key, value = parse_override(item)
        overridden.add(key)
        name, _, sub = key.partition(".")
        if name in FREE_TABLES and sub:  # one entry of a user law's own table
            table = dict(flat.get(name, {}))
            table[sub] = value
            flat[name] = table
            continue
        if key in SECTIONS:  # a section's name used as a key: say so, and how to set one
            raise ScenarioError(_section_as_key(key, value))
        if key not in RULES:
            raise ScenarioError(_unknown(key))
        flat[key] = value
    values: dict[str, Any] = {}
    for key, value in flat.items():
        if key not in RULES:
            raise ScenarioError(_unknown(key))
        values[key] = RULES[key].check(key, value)
    scenario = _start_size(_build(values), values, overridden)
    check_consistency(scenario)
    idle = check_unused(scenario, values, mode, overridden)
    if idle:  # file keys the overrides left doing nothing: back to their defaults
        scenario = _start_size(_build({k: v for k, v in values.items() if k not in idle}),
                               values, overridden)
    return resolve_timeseries(scenario)


# output.timeseries = "auto": timeseries.parquet above this many rows (vehicle-samples, the
# comparison runs' included), about 110 MB of CSV; below, timeseries.csv. Measured, 1,000
# followers for 10 s at 100 Hz (1,002,001 rows): the CSV writer 3.0 s for 220 MB, Parquet
# 2.0 s for 100 MB (docs/performance.md)
AUTO_PARQUET_ROWS = 500_000


def resolve_timeseries(s: Scenario) -> Scenario:
    """``s`` with output.timeseries = "auto" made "csv" or "parquet" (Parquet for a run of
    more than :data:`AUTO_PARQUET_ROWS` rows, if pyarrow is installed); any other choice as
    it is."""
    o = s.output
    if o.timeseries != "auto":
        return s
    rows = (round(s.duration * o.record_rate) + 1) * (1 + len(s.compare)) * s.vehicles
    return dataclasses.replace(s, output=dataclasses.replace(
        o, timeseries="parquet" if rows > AUTO_PARQUET_ROWS and _have_pyarrow() else "csv"))


def _have_pyarrow() -> bool:
    try:
        import pyarrow.parquet  # noqa: F401  (whether it imports; the writer uses it next)
    except ImportError:
        return False
    return True


def _start_size(s: Scenario, values: Mapping[str, Any], overridden: Collection[str]) -> Scenario:
    """A start that fits the swarm when the user chose no start size: none given at all, or
    the file's, made too small by overrides (said: a warning). A start size given with --set,
    or a file's that is too small by itself, is left for the start check to refuse."""
    if "initial.radius" not in values:
        return fit_start(s)
    if "initial.radius" in overridden or not overridden:
        return s
    fitted = fit_start(s)
    if fitted.initial.radius != s.initial.radius:
        warnings.warn(f"initial.radius (from the scenario file) {s.initial.radius:g} m is too "
                      f"small a start for {s.followers} followers; starting at "
                      f"{fitted.initial.radius:g} m", UnusedSetting, stacklevel=3)
    return fitted


def _flatten(doc: Mapping[str, Any]) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in doc.items():
        if key in FREE_TABLES:  # a user law's own table: its Params checks the keys
            if not isinstance(value, Mapping):
                raise ScenarioError(f"{key}: must be a table ([{key}])")
            flat[key] = dict(value)
        elif key in SECTIONS:
            if not isinstance(value, Mapping):
                raise ScenarioError(f"{key}: must be a table ([{key}])")
            for sub, v in value.items():
                if isinstance(v, Mapping) and f"{key}.{sub}" not in RULES:
                    raise ScenarioError(_unknown(f"{key}.{sub}"))  # its rule says (faults.motor)
                flat[f"{key}.{sub}"] = v
        elif isinstance(value, Mapping):
            raise ScenarioError(_unknown_section(key))
        else:
            flat[key] = value
    return flat


def _printable(key: str) -> str:
    """A key as it can be shown on one line (odd characters quoted)."""
    return key if key.isprintable() and key.strip() == key and key else repr(key)


def _section_keys(section: str) -> list[str]:
    return sorted(k.split(".", 1)[1] for k in RULES if k.startswith(section + "."))


def _top_names() -> list[str]:
    """The top-level keys and the sections, as a scenario file has them."""
    return sorted([k for k in RULES if "." not in k] + [f"[{s}]" for s in SECTIONS])


def _unknown(key: str) -> str:
    shown = _printable(str(key))
    section = str(key).split(".", 1)[0]
    if "." in key and section in SECTIONS:
        keys = _section_keys(section)
        hint = did_you_mean(key, [f"{section}.{k}" for k in keys])
        return f"{shown}: unknown key{hint} (known in [{section}]: {', '.join(keys)})"
    if "." in key:  # a section that does not exist: the closest key of the sections that do
        hint = did_you_mean(key, [k for k in RULES if "." in k])
        sections = ", ".join(f"[{s}]" for s in sorted(SECTIONS))
        return f"{shown}: unknown section [{_printable(section)}]{hint} (sections: {sections})"
    hint = did_you_mean(key, [k for k in RULES if "." not in k] + sorted(SECTIONS))
    return f"{shown}: unknown key{hint} (known: {', '.join(_top_names())})"


def _unknown_section(name: str) -> str:
    """A table in the file whose name is no section."""
    hint = did_you_mean(str(name), sorted(SECTIONS), shown="[{}]")
    sections = ", ".join(f"[{s}]" for s in sorted(SECTIONS))
    return f"[{_printable(str(name))}]: unknown section{hint} (sections: {sections})"


def _section_as_key(section: str, value: Any) -> str:
    """``--set formation=3``: a section is set one key at a time."""
    keys = _section_keys(section)
    return (f"{section}: is a section; set one of its keys as {section}.KEY=VALUE "
            f"(keys in [{section}]: {', '.join(keys)}) (got {value!r:.60})")


def _build(values: Mapping[str, Any]) -> Scenario:
    top: dict[str, Any] = {}
    sections: dict[str, dict[str, Any]] = {s: {} for s in SECTIONS}
    for key, v in values.items():
        if "." in key:
            sec, sub = key.split(".", 1)
            sections[sec][sub] = v
        else:
            top[key] = v
    default = Scenario()
    for sec, kw in sections.items():  # [vehicle]: its preset's values, the keys beside it over
        base = PRESETS[kw.get("preset", "paper")] if sec == "vehicle" else getattr(default, sec)
        top[sec] = dataclasses.replace(base, **kw)
    if top["sensors"].enabled:  # the source's presets, resolved: the run's record names them
        top["sensors"] = top["sensors"].resolved()
    return Scenario(**top)
