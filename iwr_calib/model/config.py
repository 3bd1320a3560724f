"""Robot geometry configs: finding, reading and validating the YAML files of ``robots/config``.

A config describes one IWR geometry in SI units (see ``robots/config/iwr.yaml`` for the
annotated reference).  Its carriage is given either as generic ``joints`` (placement of each
joint frame in its parent, local axis x/y/z) or as a Paul-convention ``dh`` table; the hexapod as
A_i in the hexapod base frame H and B_i in the tool frame T.  Calibrated robots are exported as
configs of the generic form, so ``load_robot(path)`` reads them back.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import yaml

from iwr_calib.errors import ConfigError

FORMAT = "iwr-calib/robot"
VERSION = 1
ROBOT_FAMILY = "iwr"

#: The package's own folder.  The robot description (``robots/`` at the top of the repository)
#: and the thesis' data files are reached through ``iwr_calib/_robots`` and ``iwr_calib/_data``
#: (symbolic links in the repository, copies in a wheel), so a plain ``pip install .`` finds them.
PACKAGE_DIR = Path(__file__).resolve().parents[1]
ROBOTS_DIR = PACKAGE_DIR / "_robots"
DATA_DIR = PACKAGE_DIR / "_data"
CONFIG_DIR = ROBOTS_DIR / "config"
XACRO_PATH = ROBOTS_DIR / "iwr.urdf.xacro"
LOOPS_PATH = ROBOTS_DIR / "iwr_loops.yaml"

CARRIAGE_JOINTS = ("q1", "q2", "q3", "q4")
LEG_JOINTS = ("l1", "l2", "l3", "l4", "l5", "l6")
ACTUATED_JOINTS = CARRIAGE_JOINTS + LEG_JOINTS


def builtin_configs() -> list[str]:
    """Names of the geometry configs shipped with the package (``iwr``, ``thesis_dh``, ...)."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yaml") if not p.stem.startswith("wires"))


def resolve_config(config: str | Path) -> Path:
    """Path of a config given by built-in name (``"iwr"``) or by file path."""
    text = str(config)
    if not text.endswith((".yaml", ".yml")) and (CONFIG_DIR / f"{text}.yaml").is_file():
        return CONFIG_DIR / f"{text}.yaml"
    path = Path(text).expanduser()
    if path.is_file():
        return path.resolve()
    known = ", ".join(builtin_configs())
    raise ConfigError(f"robot config '{text}' not found (not a file, nor one of: {known})")


def _finite_list(value: Any, n: int, where: str) -> list[float]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ConfigError(f"{where}: expected a list of {n} numbers, got {value!r}")
    out = []
    for x in value:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ConfigError(f"{where}: {x!r} is not a finite number")
        out.append(float(x))
    return out


def _number(value: Any, where: str) -> float:
    return _finite_list([value], 1, where)[0]


def _placement(entry: Any, where: str) -> dict:
    if not isinstance(entry, dict):
        raise ConfigError(f"{where}: expected a mapping with xyz and rpy")
    return {"xyz": _finite_list(entry.get("xyz"), 3, f"{where}.xyz"),
            "rpy": _finite_list(entry.get("rpy", [0.0, 0.0, 0.0]), 3, f"{where}.rpy")}


def _range(value: Any, where: str) -> list[float]:
    lo, hi = _finite_list(value, 2, where)
    if not lo < hi:
        raise ConfigError(f"{where}: lower bound {lo} is not below upper bound {hi}")
    return [lo, hi]


def validate_config(cfg: Any, source: str) -> dict:
    """Check a parsed robot config; return it normalised (floats, defaults filled in).

    Raises :class:`ConfigError` naming the file and the key for anything malformed, of another
    format version, or for another robot family.
    """
    if not isinstance(cfg, dict):
        raise ConfigError(f"{source}: not a robot config (expected a YAML mapping)")
    if cfg.get("format") != FORMAT:
        raise ConfigError(f"{source}: not a robot config (format is {cfg.get('format')!r}, expected {FORMAT!r})")
    if cfg.get("version") != VERSION:
        raise ConfigError(f"{source}: robot config version {cfg.get('version')!r} is not supported (this is version {VERSION})")
    if cfg.get("robot") != ROBOT_FAMILY:
        raise ConfigError(f"{source}: config is for robot {cfg.get('robot')!r}, not {ROBOT_FAMILY!r}")
    out = dict(cfg)
    out["name"] = str(cfg.get("name", Path(source).stem))
    out["base"] = _placement(cfg.get("base", {"xyz": [0, 0, 0]}), f"{source}: base")
    car = cfg.get("carriage")
    if not isinstance(car, dict) or ("joints" in car) == ("dh" in car):
        raise ConfigError(f"{source}: carriage must have exactly one of 'joints' or 'dh'")
    key = "joints" if "joints" in car else "dh"
    rows = car[key]
    if not isinstance(rows, list) or len(rows) != 4:
        raise ConfigError(f"{source}: carriage.{key} must list the 4 joints q1..q4")
    new_rows = []
    for k, row in enumerate(rows):
        where = f"{source}: carriage.{key}[{k}]"
        if not isinstance(row, dict):
            raise ConfigError(f"{where}: expected a mapping")
        if row.get("name") != CARRIAGE_JOINTS[k]:
            raise ConfigError(f"{where}: name must be {CARRIAGE_JOINTS[k]!r}, got {row.get('name')!r}")
        if row.get("type") not in ("prismatic", "revolute"):
            raise ConfigError(f"{where}: type must be prismatic or revolute, got {row.get('type')!r}")
        new = {"name": row["name"], "type": row["type"],
               "offset": _number(row.get("offset", 0.0), f"{where}.offset"),
               "range": _range(row.get("range"), f"{where}.range")}
        if key == "joints":
            if row.get("axis") not in ("x", "y", "z"):
                raise ConfigError(f"{where}: axis must be x, y or z (of the joint frame), got {row.get('axis')!r}")
            new["axis"] = row["axis"]
            new.update(_placement(row, where))
        else:
            for name in ("theta", "d", "a", "alpha"):
                new[name] = _number(row.get(name), f"{where}.{name}")
        new_rows.append(new)
    out["carriage"] = {key: new_rows}
    if key == "joints":
        out["carriage"]["tip"] = _placement(car.get("tip"), f"{source}: carriage.tip")
    hx = cfg.get("hexapod")
    if not isinstance(hx, dict):
        raise ConfigError(f"{source}: missing 'hexapod' section")
    new_hx = dict(hx)
    for name in ("A", "B"):
        pts = hx.get(name)
        if not isinstance(pts, list) or len(pts) != 6:
            raise ConfigError(f"{source}: hexapod.{name} must list 6 points")
        new_hx[name] = [_finite_list(p, 3, f"{source}: hexapod.{name}[{i}]") for i, p in enumerate(pts)]
    new_hx["leg_offsets"] = _finite_list(hx.get("leg_offsets", [0.0] * 6), 6, f"{source}: hexapod.leg_offsets")
    new_hx["leg_range"] = _range(hx.get("leg_range"), f"{source}: hexapod.leg_range")
    new_hx["home"] = _placement(hx.get("home"), f"{source}: hexapod.home")
    out["hexapod"] = new_hx
    _check_metres(out, source)
    if cfg.get("stiffness") is not None:
        out["stiffness"] = validate_stiffness(cfg["stiffness"], source, new_hx["leg_range"])
    elif "stiffness" in out:
        del out["stiffness"]           # an empty block: the defaults
    return out


_MAX_LENGTH_M = 50.0  # a robot config length beyond this is millimetres read as metres


_STIFFNESS_KEYS = ("carriage", "hose_bulk_modulus", "cylinder")
_CYLINDER_KEYS = {  # key: (lowest plausible, highest plausible, unit, what a value outside suggests)
    "bore": (0.0, 1.0, "m", "millimetres"), "rod": (0.0, 1.0, "m", "millimetres"),
    "dead_volume": (0.0, 0.01, "m^3", "litres"),
    "water_bulk_modulus": (1e6, 1e13, "Pa", "GPa or MPa"), "cylinder_bulk_modulus": (1e6, 1e13, "Pa", "GPa or MPa"),
    "stroke_zero": (0.0, _MAX_LENGTH_M, "m", "millimetres"), "length": (0.0, _MAX_LENGTH_M, "m", "millimetres"),
}


def _positive(value: Any, where: str, lo: float = 0.0, hi: float = math.inf, unit: str = "",
              suggests: str = "") -> float:
    if isinstance(value, str):
        raise ConfigError(f"{where}: {value!r} is text, not a number (YAML reads 5e7 as text: write 5.0e+7)")
    x = _number(value, where)
    if not x > lo:
        raise ConfigError(f"{where}: {x:g} must be above {lo:g}{' ' + unit if unit else ''}")
    if not x < hi:
        raise ConfigError(f"{where}: {x:g} {unit} is not plausible (at most {hi:g} {unit}); the value looks like "
                          f"{suggests} (configs are SI)")
    return x


def validate_stiffness(block: Any, source: str, leg_range: list[float]) -> dict:
    """The ``stiffness`` block of a robot config, checked and completed with the defaults.

    Keys (all optional, SI): ``carriage`` {q1..q4: lambda (N/m, N/m, N m/rad, N m/rad)},
    ``hose_bulk_modulus`` (Pa, one number or six), ``cylinder`` {bore, rod (m), dead_volume (m^3),
    water_bulk_modulus, cylinder_bulk_modulus (Pa), stroke_zero, length (m)}.  The cylinder's
    stroke must cover the leg range.  :class:`ConfigError` names the key of a bad value.
    """
    from iwr_calib.model.stiffness import spec_from_config

    where = f"{source}: stiffness"
    if not isinstance(block, dict):
        raise ConfigError(f"{where}: expected a mapping with {', '.join(_STIFFNESS_KEYS)}")
    unknown = sorted(set(block) - set(_STIFFNESS_KEYS))
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r} (expected {', '.join(_STIFFNESS_KEYS)})")
    clean: dict = {}
    car = block.get("carriage")
    if car is not None:
        if not isinstance(car, dict) or not set(car) <= set(CARRIAGE_JOINTS):
            raise ConfigError(f"{where}.carriage: expected a mapping of q1..q4 to stiffnesses (N/m, N/m, N m/rad, N m/rad)")
        clean["carriage"] = {k: _positive(v, f"{where}.carriage.{k}") for k, v in car.items()}
    hose = block.get("hose_bulk_modulus")
    if hose is not None:
        values = hose if isinstance(hose, list) else [hose]
        if len(values) not in (1, 6):
            raise ConfigError(f"{where}.hose_bulk_modulus: expected one number or six (l1..l6), got {len(values)}")
        lo, hi, unit, sug = _CYLINDER_KEYS["water_bulk_modulus"]
        clean["hose_bulk_modulus"] = [_positive(v, f"{where}.hose_bulk_modulus" + (f"[{i}]" if len(values) > 1 else ""),
                                                lo, hi, unit, sug) for i, v in enumerate(values)]
        if len(values) == 1:
            clean["hose_bulk_modulus"] = clean["hose_bulk_modulus"][0]
    cyl = block.get("cylinder")
    if cyl is not None:
        if not isinstance(cyl, dict):
            raise ConfigError(f"{where}.cylinder: expected a mapping with {', '.join(_CYLINDER_KEYS)}")
        unknown = sorted(set(cyl) - set(_CYLINDER_KEYS))
        if unknown:
            raise ConfigError(f"{where}.cylinder: unknown key {unknown[0]!r} (expected {', '.join(_CYLINDER_KEYS)})")
        clean["cylinder"] = {}
        for key, value in cyl.items():
            lo, hi, unit, sug = _CYLINDER_KEYS[key]
            if key == "stroke_zero":   # the leg reading at stroke 0: zero or negative is possible
                x = _positive(value, f"{where}.cylinder.{key}", -math.inf, math.inf)
                if abs(x) > hi:
                    raise ConfigError(f"{where}.cylinder.{key}: {x:g} m is not plausible (at most {hi:g} m); the "
                                      "value looks like millimetres (configs are SI)")
                clean["cylinder"][key] = x
                continue
            clean["cylinder"][key] = _positive(value, f"{where}.cylinder.{key}", lo, hi, unit, sug)
    try:
        spec = spec_from_config(clean)
    except ValueError as err:
        raise ConfigError(f"{where}.cylinder: {err}") from None
    c = spec.cylinder
    lo, hi = leg_range
    if lo < c.stroke_zero - 1e-9 or hi > c.stroke_zero + c.length + 1e-9:
        raise ConfigError(f"{where}.cylinder: the stroke [{c.stroke_zero:g}, {c.stroke_zero + c.length:g}] m "
                          f"(stroke_zero, stroke_zero + length) does not cover hexapod.leg_range [{lo:g}, {hi:g}] m")
    return spec.to_config()


def _check_metres(cfg: dict, source: str) -> None:
    """Refuse lengths no IWR can have (a config written in millimetres): configs are SI."""
    key = "joints" if "joints" in cfg["carriage"] else "dh"
    items = [("base.xyz", cfg["base"]["xyz"])]
    for k, row in enumerate(cfg["carriage"][key]):
        where = f"carriage.{key}[{k}]"
        items += [(f"{where}.xyz", row.get("xyz", [])), (f"{where}.d", [row.get("d", 0.0)]),
                  (f"{where}.a", [row.get("a", 0.0)])]
        if row["type"] == "prismatic":
            items += [(f"{where}.offset", [row["offset"]]), (f"{where}.range", row["range"])]
    if "tip" in cfg["carriage"]:
        items.append(("carriage.tip.xyz", cfg["carriage"]["tip"]["xyz"]))
    hx = cfg["hexapod"]
    items += [(f"hexapod.A[{i}]", a) for i, a in enumerate(hx["A"])]
    items += [(f"hexapod.B[{i}]", b) for i, b in enumerate(hx["B"])]
    items += [("hexapod.leg_offsets", hx["leg_offsets"]), ("hexapod.leg_range", hx["leg_range"]),
              ("hexapod.home.xyz", hx["home"]["xyz"])]
    for where, values in items:
        for x in values:
            if abs(x) > _MAX_LENGTH_M:
                raise ConfigError(f"{source}: {where}: {x:g} m is not a plausible length (above "
                                  f"{_MAX_LENGTH_M:g} m); the config looks like millimetres (configs are SI: m, rad)")


def read_config(config: str | Path) -> tuple[dict, Path]:
    """Read and validate a robot config given by name or path; return ``(config, path)``."""
    path = resolve_config(config)
    try:
        raw = yaml.safe_load(path.read_text())
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: cannot read robot config (not UTF-8 text)") from None
    except (OSError, yaml.YAMLError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ConfigError(f"{path}: cannot read robot config ({first})") from None
    return validate_config(raw, str(path)), path


def read_loops(path: Path = LOOPS_PATH) -> list[dict]:
    """The loop closures of ``robots/iwr_loops.yaml``: a list of {name, frame1, frame2, type}."""
    try:
        raw = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"{path}: cannot read loop file ({err})") from None
    if not isinstance(raw, dict) or raw.get("format") != "iwr-calib/loops" or raw.get("version") != 1:
        raise ConfigError(f"{path}: not an iwr-calib loop file of version 1")
    loops = raw.get("loops")
    if not isinstance(loops, list) or not loops:
        raise ConfigError(f"{path}: 'loops' must be a non-empty list")
    for i, loop in enumerate(loops):
        if not isinstance(loop, dict) or loop.get("type") != "3d" or not {"frame1", "frame2"} <= set(loop):
            raise ConfigError(f"{path}: loops[{i}] must have frame1, frame2 and type 3d")
    return loops
