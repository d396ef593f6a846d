"""Write docs/scenarios.md, the reference of the scenario file format, from the schema itself.

    .venv/bin/python docs/gen_scenarios.py            # rewrite docs/scenarios.md
    .venv/bin/python docs/gen_scenarios.py --check    # exit 1 if docs/scenarios.md is not what this writes

The sections and fields are those of `mmtrack.config.scenario.Scenario` (obstacle shapes from
`mmtrack.core.shapes.SHAPES`), walked in their order. For each field: its dotted path, type, unit,
default, bound, the paper's symbol and its meaning. Bounds are pydantic's `Field` constraints and
`Literal` choices; a field without either also shows what its section's own validator refuses
(probed with 0, or zeros for a list of numbers). Meanings are the source comments at the field,
sections open with their class's docstring. Units and paper symbols come from the tables below;
`_deg` fields are degrees and obstacle shapes metres by rule. Drake's config structs under
`simulation` list their fields, mmtrack's defaults (and Drake's where they differ) and the string
values accepted (probed), with a link to Drake's documentation. tests/test_docs.py fails when the
committed file differs.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import io
import re
import sys
import textwrap
import tokenize
import types
import typing
from pathlib import Path
from typing import Any, Iterator

import annotated_types
import yaml
from pydantic import TypeAdapter, ValidationError
from pydrake.common.yaml import yaml_dump_typed

from mmtrack.config import formats, scenario
from mmtrack.config.scenario import Scenario
from mmtrack.core.shapes import SHAPES

OUT = Path(__file__).resolve().parent / "scenarios.md"
COMMAND = ".venv/bin/python docs/gen_scenarios.py"

# Units by dotted path (`[i]` for any list entry). Rules cover the rest: `*_deg` is deg, `*_hz` Hz, `*_s` s,
# and every number of an obstacle's shape is m.
UNITS = {
    "workspace.x": "m", "workspace.y": "m",
    "obstacles[i].height": "m",
    "object.size": "m", "object.mass": "kg", "object.start": "m",
    "team.formation_radius": "m", "team.grasp_radius": "m",
    "team.base.radius": "m", "team.base.height": "m", "team.base.mass": "kg",
    "team.base.lateral_damping": "N·s/m", "team.base.drive_force_limit": "N", "team.base.lateral_slip_bound": "m",
    "team.bushing.translational_stiffness": "N/m", "team.bushing.translational_damping": "N·s/m",
    "team.bushing.rotational_stiffness": "N·m/rad", "team.bushing.rotational_damping": "N·m·s/rad",
    "task.horizon": "s", "task.max_object_speed": "m/s",
    "maps2.robustness_margin": "m", "maps2.clearance_check_step": "m", "maps2.descent_margin": "m",
    "maps2.robustness_dt": "s", "maps2.window_padding": "s",
    "smoothing.dt": "s", "smoothing.sigma": "grid steps", "smoothing.robustness_dt": "s",
    "smoothing.max_sample_gap": "s",
    "footprint.centroid_tolerance": "m", "footprint.max_base_speed": "m/s", "footprint.height_tolerance": "m",
    "footprint.obstacle_margin": "m", "footprint.min_base_distance": "m", "footprint.max_yaw_rate_deg": "deg/s",
    "footprint.reach_max": "m", "footprint.reach_object_distance": "m", "footprint.replan_clearance_step": "m",
    "ik.base_tolerance": "m", "ik.base_hold": "m", "ik.recovery_hold": "m", "ik.collision_alpha": "1/m²",
    "ik.collision_d_safe": "m",
    "ik.activation_distance": "m", "ik.self_alpha": "1/m²", "ik.self_d_safe": "m", "ik.grasp_tolerance": "m",
    "ik.object_error_tolerance": "m", "ik.max_joint_step": "rad or m", "ik.lateral_band": "m per update",
    "controller.kp_base": "N/m (x, y), N·m/rad (yaw)", "controller.kv_base": "N·s/m (x, y), N·m·s/rad (yaw)",
    "controller.kp_arm": "N·m/rad", "controller.kv_arm": "N·m·s/rad",
    "simulation.plant.time_step": "s", "simulation.plant.penetration_allowance": "m",
    "simulation.plant.stiction_tolerance": "m/s",
    "simulation.simulator.max_step_size": "s", "simulation.simulator.start_time": "s",
    "simulation.visualization.publish_period": "s",
    "perturbations.input_disturbance.joints": "N·m", "perturbations.input_disturbance.base_xy": "N",
    "perturbations.input_disturbance.base_yaw": "N·m",
    "perturbations.object_push.force": "N", "perturbations.object_push.torque": "N·m",
    "perturbations.object_force.force": "N", "perturbations.object_force.torque": "N·m",
    "perturbations.measurement.position_std": "rad (m for base x, y)",
    "perturbations.measurement.velocity_std": "rad/s (m/s for base x, y)",
    "perturbations.measurement.position_step": "rad (m for base x, y)",
    "perturbations.measurement.velocity_step": "rad/s (m/s for base x, y)",
    "perturbations.timing.ik_latency_ms": "ms",
}

# Names a text field accepts beyond its type (checked by its section's validator).
CHOICES = {"team.arm": scenario.ARM_NAMES}

# The paper's symbols (equations by their printed numbers and LaTeX labels: (12) eq_passage:opt,
# (13) eq_passage:ik, (14) eq_passage:control; sections as the project numbers them).
SYMBOLS = {
    "team.n_robots": "N",
    "team.grasp_model": "the linear-bushing grasp of Section 4.2",
    "team.bushing": "the bushing of Section 4.2",
    "task.formula": "φ (Section 4.1; syntax (8), predicates (9))",
    "task.horizon": "t_max",
    "smoothing.dt": "spacing of the dense grid {t_j} (Section 3.1)",
    "smoothing.sigma": "σ of the Gaussian weights w_n (Section 3.1)",
    "footprint.n_steps": "K of (12)",
    "footprint.pair_weight": "w_i of (12a) `line_passage:cost`",
    "footprint.centroid_tolerance": "ε of (12b) `line_passage:centroid` (here a distance)",
    "footprint.max_base_speed": "η = max_base_speed · t_max / K of (12c) `line_passage:smooth`",
    "footprint.height_tolerance": "δ of (12d) `line_passage:object_height`",
    "footprint.kappa": "κ of (12d) `line_passage:object_height`",
    "footprint.superellipse_exponent": "the exponent of F_ℓ in (12e) `line_passage:obstacle` (4 in the paper)",
    "footprint.obstacle_margin": "with the base radius, the margin ρ_ℓ of (12e) `line_passage:obstacle`",
    "footprint.holonomic": "the nonholonomic bases remarked after (12)",
    "ik.rate_hz": "1 / (t_{k+1} − t_k), the IK update times (Section 3.4)",
    "ik.max_iterations": "the fixed iteration budget (the Remark after (13))",
    "ik.base_tolerance": "ν of (13d) `line_passage:blim`",
    "ik.collision_alpha": "α of φ(d) in c_collision, (13a) `line_passage:ikcost`",
    "ik.collision_d_safe": "d_safe of φ(d) in c_collision, (13a)",
    "ik.collision_weight": "the scale of the weight w_{r,o}(d) of φ(d), (13a)",
    "ik.activation_distance": "the selective activation of the collision cost (Section 4.2)",
    "ik.distance_route": "AutoDiff for collision penalties (Section 4.2)",
    "ik.posture_weight": "weight of ‖q_des[k] − q_0‖² in (13a) (1 in the paper)",
    "ik.object_weight": "weight of the object term of (13a) (1 in the paper)",
    "ik.self_collision": "the forbidden pairs of (10) `eq:selfcollision`",
    "ik.grasp_tolerance": "how closely a solve must meet (13b) `rigidp`, (13c) `rigidr`",
    "controller.kp_base": "k_p (K_p) of (14) `eq_passage:control`",
    "controller.kv_base": "k_v (K_v) of (14)",
    "controller.kp_arm": "k_p (K_p) of (14)",
    "controller.kv_arm": "k_v (K_v) of (14)",
    "perturbations.input_disturbance": "w_i(t), the input disturbance of the ISS argument after (14) (Section 3.4)",
    "perturbations.timing.ik_latency_ms": "a delay of t_k in the hold of (14)",
}

DRAKE_DOCS = "https://drake.mit.edu/pydrake/{module}.html#{module}.{name}"


# --- the schema, walked --------------------------------------------------------------------------------

@dataclasses.dataclass
class Row:
    path: str
    type: str
    unit: str = ""
    default: str = ""
    bound: str = ""
    symbol: str = ""
    meaning: str = ""


@dataclasses.dataclass
class Section:
    path: str  # "" for the top level
    title: str
    text: str
    rows: list[Row]
    drake: bool = False


def _strip(annotation: Any) -> tuple[Any, bool]:
    """The annotation without `Annotated[...]` and `| None`; whether it was `| None`."""
    optional = False
    while True:
        origin, args = typing.get_origin(annotation), typing.get_args(annotation)
        if origin is typing.Annotated:
            annotation = args[0]
        elif origin in (typing.Union, types.UnionType) and len(args) == 2 and type(None) in args:
            annotation, optional = next(a for a in args if a is not type(None)), True
        else:
            return annotation, optional


def _is_section(t: Any) -> bool:
    return dataclasses.is_dataclass(t) and isinstance(t, type)


def _is_drake(t: Any) -> bool:
    return isinstance(t, type) and t.__module__.startswith("pydrake") and hasattr(t, "__fields__")


def _type_name(t: Any) -> str:
    t, _ = _strip(t)
    origin, args = typing.get_origin(t), typing.get_args(t)
    if origin is typing.Literal:
        return "text"
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return f"list of {_type_name(args[0])}"
        if len(set(args)) == 1 and len(args) > 3:
            return f"[{_type_name(args[0])} × {len(args)}]"
        return "[" + ", ".join(_type_name(a) for a in args) + "]"
    if origin is list:
        inner = args[0]
        return "list of mappings" if _is_section(_strip(inner)[0]) else f"list of {_type_name(inner)}"
    if origin is dict:
        return f"mapping: {_type_name(args[0])} → {_type_name(args[1])}"
    if _is_drake(t):
        return f"mapping: Drake `{t.__name__}`"
    if _is_section(t):
        return "mapping"
    return {bool: "true / false", int: "integer", float: "number", str: "text"}.get(t, f"`{getattr(t, '__name__', t)}`")


def _inline(value: Any) -> str:
    """A value as inline YAML."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_inline(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_inline(v)}" for k, v in value.items()) + "}"
    return str(value)


def _bound(info: Any, t: Any) -> str:
    t, _ = _strip(t)
    parts = []
    for m in info.metadata:
        for cls, sign, attr in ((annotated_types.Gt, ">", "gt"), (annotated_types.Ge, "≥", "ge"),
                                (annotated_types.Lt, "<", "lt"), (annotated_types.Le, "≤", "le")):
            if isinstance(m, cls):
                parts.append(f"{sign} {getattr(m, attr)}")
    if typing.get_origin(t) is typing.Literal:
        parts.append("one of " + ", ".join(f"`{a}`" for a in typing.get_args(t)))
    return ", ".join(parts)


def _filler(info: Any) -> Any:
    """A value a required field accepts: its lower bound or 1 for a number, increasing positives for a tuple."""
    t, _ = _strip(info.annotation)
    if t in (int, float):
        low = 1
        for m in info.metadata:
            low = max(low, getattr(m, "ge", low), getattr(m, "gt", low - 1) + 1)
        return t(low)
    if typing.get_origin(t) is tuple and all(a in (int, float) for a in typing.get_args(t)):
        return [float(i + 1) for i in range(len(typing.get_args(t)))]
    if t is str:
        return "x"
    return None


def _choices(path: str) -> str:
    """The names `CHOICES` lists for the field at `path`, as a bound; '' if none."""
    return "one of " + ", ".join(f"`{c}`" for c in CHOICES[path]) if path in CHOICES else ""


def _refused(cls: type, name: str) -> str:
    """What `cls`'s own validation says of 0 (zeros for a tuple of numbers) at field `name`; '' if it takes it."""
    fields = cls.__pydantic_fields__
    t, _ = _strip(fields[name].annotation)
    if t in (int, float):
        probe: Any = 0
    elif typing.get_origin(t) is tuple and typing.get_args(t)[1:] == (Ellipsis,):
        probe = [0.0]
    elif typing.get_origin(t) is tuple and all(a in (int, float) for a in typing.get_args(t)):
        probe = [0.0] * len(typing.get_args(t))
    else:
        return ""
    data = {n: _filler(f) for n, f in fields.items() if f.is_required()}
    if any(v is None for v in data.values()):
        return ""
    data[name] = probe
    try:
        TypeAdapter(cls).validate_python(data)
    except ValidationError as e:
        err = e.errors()[0]
        msg = err["msg"].removeprefix("Value error, ")
        if not err["loc"] and msg.startswith(f"{name}: "):  # the section's validator, naming the field
            return msg.split(": ", 1)[1]
    return ""


def _field_comments(cls: type) -> dict[str, str]:
    """The comments above each field of `cls`'s source (a block of comment lines) and at its end, joined."""
    try:
        src = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    lines = src.splitlines()
    comments = {tok.start[0]: tok.string for tok in tokenize.generate_tokens(io.StringIO(src).readline)
                if tok.type == tokenize.COMMENT}
    found = {}
    for node in ast.parse(src).body[0].body:
        if not (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)):
            continue
        above, n = [], node.lineno - 1
        while n >= 1 and lines[n - 1].lstrip().startswith("#"):
            above.insert(0, comments[n])
            n -= 1
        trailing = [comments[i] for i in range(node.lineno, node.end_lineno + 1) if i in comments]
        text = " ".join(c.lstrip("#").strip() for c in above + trailing)
        if text:
            found[node.target.id] = text
    return found


def _doc(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    return "" if doc.startswith(f"{getattr(obj, '__name__', '')}(") else doc  # a dataclass's generated signature


def _unit(path: str, name: str, t: Any) -> str:
    if path in UNITS:
        return UNITS[path]
    if name.endswith("_deg"):
        return "deg"
    if name.endswith("_hz"):
        return "Hz"
    if name.endswith("_s"):
        return "s"
    parts = path.split(".")
    if parts[0] == "obstacles[i]" and len(parts) > 1 and parts[1] in SHAPES and "float" in repr(_strip(t)[0]):
        return "m"
    return ""


def _walk(cls: type, prefix: str, title: str, text: str) -> Iterator[Section]:
    """The section of the pydantic dataclass `cls` at `prefix`, then its subsections in field order."""
    comments = _field_comments(cls)
    rows, subsections = [], []
    for name, info in cls.__pydantic_fields__.items():
        path = f"{prefix}.{name}" if prefix else name
        t, optional = _strip(info.annotation)
        row = Row(path, _type_name(info.annotation), _unit(path, name, info.annotation), bound=_bound(info, t),
                  symbol=SYMBOLS.get(path, ""), meaning=comments.get(name, ""))
        if info.is_required():
            row.default = "required"
        elif info.default_factory is not None:
            value = info.default_factory()
            row.default = "see below" if _is_section(t) or _is_drake(t) else _inline(value)
        else:
            row.default = "—" if info.default is None and optional else _inline(info.default)
        row.bound = row.bound or _refused(cls, name) or _choices(path)
        item = typing.get_args(t)[0] if typing.get_origin(t) is list else None
        if prefix == "obstacles[i]" and name in SHAPES:
            shape = SHAPES[name]
            module_doc = _doc(sys.modules[shape.__module__]).split("\n\n")[0]
            row.meaning = row.meaning or " ".join(module_doc.split())
            row.default = "—"
            if _is_section(t):
                subsections.append(_walk(t, path, f"`{path}`: `{shape.__name__}`", module_doc))
        elif _is_section(t):
            subsections.append(_walk(t, path, f"`{path}`: `{t.__name__}`", _doc(t)))
        elif item is not None and _is_section(item):
            subsections.append(_walk(item, f"{path}[i]", f"`{path}[i]`: `{item.__name__}`", _doc(item)))
        elif _is_drake(t):
            subsections.append(iter([_drake_section(cls, name, path)]))
        rows.append(row)
    yield Section(prefix, title, text, rows)
    for sub in subsections:
        yield from sub


def _drake_section(parent: type, name: str, path: str) -> Section:
    """The section of field `name` of `parent`, one of Drake's config structs, at `path`."""
    schema, _ = _strip(parent.__pydantic_fields__[name].annotation)
    ours, theirs = parent.__pydantic_fields__[name].default_factory(), schema()
    ours_yaml, theirs_yaml = (yaml.safe_load(yaml_dump_typed(c)) for c in (ours, theirs))
    rows = []
    for f in schema.__fields__:
        key = f"{path}.{f.name}"
        default = f"`{_inline(ours_yaml[f.name])}`"
        if ours_yaml[f.name] != theirs_yaml[f.name]:
            default += f" (Drake's: `{_inline(theirs_yaml[f.name])}`)"
        rows.append(Row(key, _type_name(f.type) if f.type in (bool, int, float, str) else "mapping",
                        UNITS.get(key, ""), default, _drake_bound(parent, name, f.name, f.type)))
    link = DRAKE_DOCS.format(module=schema.__module__, name=schema.__name__)
    text = (f"Drake's own config struct, with Drake's field names; what each field means: [{schema.__name__}]({link}). "
            "Give only the fields to change; the others keep the defaults below.")
    return Section(path, f"`{path}`: Drake's `{schema.__name__}`", text, rows, drake=True)


def _refusal(parent: type, name: str, key: str, value: Any) -> str | None:
    """The one-line reason `parent`'s validation gives for `{name: {key: value}}`, or None if it takes it."""
    data = {n: _filler(f) for n, f in parent.__pydantic_fields__.items() if f.is_required()}
    try:
        TypeAdapter(parent).validate_python(data | {name: {key: value}})
    except ValidationError as e:
        return e.errors()[0]["msg"].removeprefix("Value error, ")
    return None


def _drake_bound(parent: type, name: str, key: str, t: type) -> str:
    """The values field `key` of the Drake struct at `parent.name` accepts, probed: a string field's
    choices, a number's refusal of 0."""
    if t is str:
        m = re.search(r"is not one of (.*)$", _refusal(parent, name, key, "?") or "")
        if not m:
            return ""
        accepted = [c for c in m.group(1).split(", ") if _refusal(parent, name, key, c) is None]
        return "one of " + ", ".join(f"`{c}`" for c in accepted)
    if t is float:
        reason = _refusal(parent, name, key, 0.0)
        return reason.split(": ", 1)[1] if reason else ""
    return ""


# --- the page ------------------------------------------------------------------------------------------

def _cell(text: str) -> str:
    text = " ".join(str(text).split())
    return text.replace("|", "\\|").replace("*", "\\*")


def _para(text: str) -> str:
    return text.replace("*", "\\*")


def _table(section: Section) -> list[str]:
    if section.drake:
        head = ["key", "type", "unit", "default", "accepted"]
        cells = [[f"`{r.path}`", r.type, r.unit, r.default, r.bound] for r in section.rows]
    else:
        head = ["key", "type", "unit", "default", "bound", "paper", "meaning"]
        cells = [[f"`{r.path}`", r.type, r.unit, f"`{r.default}`" if r.default not in ("required", "see below", "—")
                  else r.default, r.bound, r.symbol, r.meaning] for r in section.rows]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in cells]
    return lines


def _format_section() -> list[str]:
    lines = [
        "## `format`",
        "",
        f"`format: N` at the top of a file states the scenario format it is written in; a file without it is "
        f"read as the current format, **{formats.FORMAT}**. A key that moved between formats is refused wherever "
        "it appears, in one line naming its new place; `mmtrack upgrade FILE [--out NEW]` rewrites a file of an "
        "older format in the current one, its comments kept. A format newer than this mmtrack's is refused "
        "(upgrade mmtrack). The moves (`mmtrack.config.formats.MOVES`):",
        "",
        "| key before | key from then on | since format | the value |",
        "|---|---|---|---|",
    ]
    for move in formats.MOVES:
        new = f"`{'.'.join(move.new)}`" if move.new else "removed"
        lines.append(f"| `{'.'.join(move.old)}` | {new} | {move.since} | {_cell(move.how)} |")
    return lines


def _checks_section() -> list[str]:
    rings = scenario.IMPLICIT_BUSHING_RINGS
    return [
        "## Checks across fields",
        "",
        "Loading a scenario (`mmtrack.config.scenario.check_world`) also refuses, each with its one line:",
        "",
        "- two obstacles of the same name, and an obstacle whose footprint reaches outside the workspace;",
        "- an `object.start` outside the workspace or inside an obstacle, or with the object's bottom below the floor;",
        "- grasp points (`team.grasp_radius` on the bearings of the formation) off the object's top face;",
        f"- with `team.grasp_model: implicit_bushing`, bushing gains whose rotational / translational ratios lie "
        f"outside [{rings[0] ** 2:g}, {rings[1] ** 2:g}] m² (`implicit_bushing_gains`);",
        f"- a `simulation.plant.time_step` above the largest step the grasp stays stable with "
        f"(`max_time_step`): {scenario.IMPLICIT_BUSHING_MAX_STEP:g} s for `implicit_bushing`, "
        f"{scenario.WELD_MAX_STEP:g} s for `weld`, {scenario.BUSHING_MAX_STEP:g} s for `bushing` at its default "
        "gains (scaled as 1/√k and 1/c for others).",
        "",
        "`mmtrack check` goes further (`mmtrack.app.checks.check_scenario`): the formula parses and MAPS² can "
        "plan it, its waypoints are free, inside the workspace and reachable in time, and the team's initial "
        "configuration holds its grasps without a collision.",
    ]


def render() -> str:
    """docs/scenarios.md as this schema gives it."""
    module_doc = _doc(scenario).split("\n\n")
    lines = [
        "# Scenario files",
        "",
        f"<!-- Generated by docs/gen_scenarios.py from mmtrack.config.scenario; do not edit. Regenerate: {COMMAND} -->",
        "",
        _para(" ".join(module_doc[1].split())),
        "",
        _para(" ".join(module_doc[2].split())) if len(module_doc) > 2 else "",
        "",
        "The shipped scenarios (`mmtrack examples --out DIR` copies them; every command also takes them by name): "
        "`data/paper.yaml`, the paper's world, commented field by field; `data/quick.yaml`, one passage in 20 s; "
        "`data/cylinder.yaml`, a round pillar; `data/wall_gap.yaml`, four robots through a 1.7 m gap between two "
        "long walls; `data/beam.yaml`, six robots in two rows carry a 1.8 m beam through a 1.9 m gap; "
        "`data/mixed.yaml`, the paper's world with two Pandas and a UR5 (`team.robots`). "
        "`mmtrack check FILE` validates a file. Columns below: the key's "
        "dotted path (`[i]`: any entry of a list), its YAML type, unit, default (`required`: no default), the "
        "bound its value must meet, the paper's symbol, and what it does.",
        "",
    ]
    lines += _format_section() + [""]
    for section in _walk(Scenario, "", "The top level: `Scenario`", _doc(Scenario)):
        lines += [f"## {section.title}", ""]
        if section.text:
            lines += [_para(section.text), ""]
        lines += _table(section) + [""]
    lines += _checks_section()
    known = {r.path for s in _walk(Scenario, "", "", "") for r in s.rows}
    stale = sorted(set(UNITS) - known) + sorted(set(SYMBOLS) - known)
    if stale:
        raise RuntimeError(f"docs/gen_scenarios.py names fields the schema no longer has: {', '.join(stale)}")
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if docs/scenarios.md is stale")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        if OUT.read_text() != text:
            print(f"{OUT} is stale: run `{COMMAND}`", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text)
    print(f"{OUT}: {len(text.splitlines())} lines")
    return 0


if __name__ == "__main__":
    sys.exit(main())
