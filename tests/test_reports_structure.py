"""The shape of fleetins.reports: its import graph has no circle (statistics below draw.py below
pages/ below pdf.py and generate.py), no module imports another of the package inside a function
to dodge one, and the stored scenario is read through reports/stored.py only: a field the stored
dict lacks is one clear error naming run.json and the key."""

from __future__ import annotations

import ast
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

import fleetins.reports
from fleetins.engine.store import DIGEST_KEY, signed
from fleetins.reports.generate import main
from fleetins.reports.stored import StoredScenarioError, from_meta
from test_reports import schuler_fleet, write_run

PACKAGE = "fleetins.reports"
ROOT = Path(fleetins.reports.__file__).parent


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join((PACKAGE,) + parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def resolve(node: ast.ImportFrom, importer: str, is_package: bool) -> list[str]:
    """The modules an import statement names (absolute), submodules for `from . import x`."""
    if node.level:
        base = importer.split(".")
        base = base[: len(base) - node.level + (1 if is_package else 0)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    return [target] + [f"{target}.{alias.name}" for alias in node.names]


def imports(path: Path, name: str, *, inside_functions: bool) -> set[str]:
    """Modules of the package imported at module level (or, with inside_functions, only those
    imported inside a function)."""
    tree = ast.parse(path.read_text())
    known = modules()
    found = set()

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            nested = in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef))
            if isinstance(child, (ast.Import, ast.ImportFrom)) and in_function == inside_functions:
                if isinstance(child, ast.Import):
                    targets = [a.name for a in child.names]
                else:
                    targets = resolve(child, name, path.name == "__init__.py")
                found.update(t for t in targets if t in known and t != name)
            visit(child, nested)

    visit(tree, False)
    return found


def test_the_reports_import_graph_has_no_circle():
    graph = {name: imports(path, name, inside_functions=False) for name, path in modules().items()}
    assert len(graph) > 20 and f"{PACKAGE}.pages.cover" in graph
    state, circles = {}, []

    def walk(node, stack):
        state[node] = "open"
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                circles.append(stack[stack.index(nxt) :] + [nxt])
            elif nxt not in state:
                walk(nxt, stack + [nxt])
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            walk(node, [node])
    assert not circles, "import circles: " + "; ".join(" -> ".join(c) for c in circles)


def test_no_module_imports_the_package_inside_a_function():
    """A function-level import of a reports module would hold a circle open unseen; only the
    package's lazy entry points (__init__: generate_report, main) import on first use."""
    found = {
        name: sorted(imports(path, name, inside_functions=True))
        for name, path in modules().items()
        if name != PACKAGE
    }
    assert not {k: v for k, v in found.items() if v}


def test_pages_sit_above_draw_and_statistics():
    """Statistics never import a page or the drawing toolkit; draw.py imports no page."""
    graph = {name: imports(path, name, inside_functions=False) for name, path in modules().items()}
    below = ("stats", "bounds", "prediction", "theory", "allan", "validation", "stored", "budget")
    for low in below:
        upward = {m for m in graph[f"{PACKAGE}.{low}"] if ".pages" in m or m.endswith(".draw")}
        assert not upward, (low, upward)
    assert not {m for m in graph[f"{PACKAGE}.draw"] if ".pages" in m}


def test_stored_scenario_declares_its_defaults_and_names_a_missing_key(tmp_path):
    meta = {
        "seed": 7,
        "duration": 10.0,
        "scenario": {
            "name": "s",
            "latitude": 0.5,
            "longitude": 1.0,
            "course": 0.0,
            "speed": 5.0,
            "velocity_model": "course",
            "segments": [{"kind": "straight", "duration": 10.0}],
            "roll": [{"amplitude": 0.1, "omega": 0.5}],
        },
    }
    sc, sweep = from_meta(meta, "RUN/run.json")
    assert sweep is None and sc.seed == 7 and sc.duration == 10.0
    assert sc.motion.segments[0].acceleration == 0.0 and sc.motion.roll[0].phase == 0.0
    assert sc.motion.height == 0.0 and sc.gyro is None and sc.aiding == ()
    del meta["scenario"]["speed"]
    with pytest.raises(StoredScenarioError, match=r"^RUN/run.json: scenario.speed: missing"):
        from_meta(meta, "RUN/run.json")
    meta["scenario"]["speed"] = "fast"
    with pytest.raises(StoredScenarioError, match="scenario.speed: cannot be read as float"):
        from_meta(meta, "RUN/run.json")
    meta["scenario"]["speed"] = 5.0
    meta["scenario"]["segments"] = [{"kind": "straight"}]
    with pytest.raises(StoredScenarioError, match=r"scenario.segments\[0\].duration: missing"):
        from_meta(meta, "RUN/run.json")


def test_a_report_of_a_run_json_without_a_field_is_one_line_and_exit_2(tmp_path, capsys):
    t = np.arange(11) * 10.0
    run_dir = write_run(tmp_path / "run", t, schuler_fleet(4, t))
    meta_path = run_dir / "run.json"
    meta = json.loads(meta_path.read_text())
    meta["scenario"].update(
        latitude=0.5, longitude=1.0, course=0.0, velocity_model="course", segments=[]
    )  # some motion keys, but no speed
    # signed again, as the engine would have written it: a run.json whose own checksum fails is
    # damage that the store refuses before the report reads a field of it
    meta_path.write_text(json.dumps(signed({k: v for k, v in meta.items() if k != DIGEST_KEY})))
    assert main([str(run_dir), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {meta_path}: scenario.speed: missing from the stored scenario"], err
    shutil.rmtree(tmp_path / "out", ignore_errors=True)
