"""[layers] The direction of the imports: the layer contract in pyproject.toml
(``[tool.importlinter]``) holds, it is live (the same layers with two swapped are broken),
every module of the package sits in one layer, no import circle, and no module takes
another's private name.

Imports under ``if TYPE_CHECKING:`` are left out: they name a type for the reader and run
nothing. A function-level import counts like any other.
"""

import ast
import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import grimp
import pytest
from conftest import ROOT

PACKAGE = ROOT / "tdo_mj"


@pytest.fixture(scope="module")
def config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph("tdo_mj", include_external_packages=False,
                             exclude_type_checking_imports=True)


def _lint(config: dict, layers: list[str], tmp_path) -> subprocess.CompletedProcess:
    """out: ``lint-imports`` (import-linter's own command) run on the contracts, the first
    with ``layers``, from a config file of its own, on this checkout's package."""
    contracts = [{**config["contracts"][0], "layers": layers}, *config["contracts"][1:]]
    lines = ["[tool.importlinter]", f'root_package = "{config["root_package"]}"',
             "exclude_type_checking_imports = true"]
    for contract in contracts:
        lines += ["", "[[tool.importlinter.contracts]]"]
        lines += [f"{k} = {json.dumps(v)}" for k, v in contract.items()]
    cfg = tmp_path / "contract.toml"
    cfg.write_text("\n".join(lines) + "\n")
    exe = Path(sys.executable).parent / "lint-imports"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([str(exe), "--config", str(cfg), "--no-cache"], cwd=ROOT, env=env,
                          capture_output=True, text=True)


def test_the_layer_contract_holds(config, tmp_path):
    proc = _lint(config, config["contracts"][0]["layers"], tmp_path)
    n = len(config["contracts"])
    assert proc.returncode == 0 and f"{n} kept, 0 broken" in proc.stdout, proc.stdout[-3000:]


def test_the_contract_is_live_swapped_layers_are_broken(config, tmp_path):
    """The parts import the base; put the base above them and the same check must fail —
    so a kept contract is a checked one."""
    layers = list(config["contracts"][0]["layers"])
    layers[-2], layers[-1] = layers[-1], layers[-2]
    proc = _lint(config, layers, tmp_path)
    n = len(config["contracts"])
    assert proc.returncode == 1 and f"{n - 1} kept, 1 broken" in proc.stdout, proc.stdout[-3000:]


def _named(contract: dict) -> list[str]:
    return [m.strip() for layer in contract["layers"] for m in layer.split(":")]


def test_every_module_is_in_one_layer(config, graph):
    """The first contract names the package's top-level folders; each further contract
    orders the modules of one folder and names every one of them."""
    for contract in config["contracts"]:
        named = _named(contract)
        assert len(named) == len(set(named)), "a module in two layers"
        parent = min(n.rsplit(".", 1)[0] for n in named)  # the folder the contract orders
        depth = parent.count(".") + 1
        below = {m for m in graph.modules
                 if m.startswith(parent + ".") and m.count(".") == depth}
        assert below == set(named), (contract["id"], sorted(below - set(named)),
                                     sorted(set(named) - below))
    folders = {m for m in graph.modules if m.count(".") == 1}
    assert folders == {"tdo_mj.__main__"} | {m for m in folders if (PACKAGE / m[7:]).is_dir()}


def test_no_import_circle(graph):
    circles = sorted({tuple(sorted((a, b))) for a in graph.modules
                      for b in graph.find_modules_directly_imported_by(a)
                      if graph.chain_exists(importer=b, imported=a)})
    assert circles == []


def _private_uses(path) -> list[str]:
    """out: each ``from tdo_mj.x import _y`` and ``alias._y`` (alias: a name imported from
    tdo_mj) in one file, as "file:line name"."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    aliases, out = set(), []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("tdo_mj"):
            for a in node.names:
                if a.name.startswith("_") and not a.name.startswith("__"):
                    out.append(f"{path.name}:{node.lineno} {a.name}")
                aliases.add(a.asname or a.name)
        elif isinstance(node, ast.Import):
            aliases |= {a.asname or a.name.split(".")[0] for a in node.names
                        if a.name.startswith("tdo_mj")}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in aliases and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            out.append(f"{path.name}:{node.lineno} {node.value.id}.{node.attr}")
    return out


def test_no_module_takes_another_s_private_name():
    uses = [u for f in sorted(PACKAGE.rglob("*.py")) for u in _private_uses(f)]
    assert uses == []


def test_the_private_name_check_sees_one(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("from tdo_mj.core import scenario\nfrom tdo_mj.base.schema import _x\n"
                 "scenario._hidden\nscenario.public\n")
    assert _private_uses(f) == ["m.py:2 _x", "m.py:3 scenario._hidden"]


def test_the_readme_table_is_the_contract(config):
    """The README's table of layers names the contract's folders, in its order."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    table = text.split("| layer | modules |", 1)[1].split("\n\n", 1)[0]
    shown = [m.strip().removesuffix(".py").removesuffix("/") for row in table.splitlines()[2:]
             for m in row.split("|")[2].replace("`", "").split(", ")]
    assert shown == [m.removeprefix("tdo_mj.") for m in _named(config["contracts"][0])]


LAZY_OK = ("cli", "apps")  # the CLI's start: a command imports what it runs when it runs


def _function_level_own_imports(path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                mod = (node.module if isinstance(node, ast.ImportFrom) else
                       node.names[0].name if isinstance(node, ast.Import) else None)
                if mod and mod.startswith("tdo_mj"):
                    out.append(f"{path.relative_to(PACKAGE)}:{node.lineno} {mod}")
    return out


def test_the_library_layers_import_their_own_modules_at_the_top():
    """Below the applications (base, parts, core, analysis) a module imports the package's
    modules at its top: nothing there is optional or slow to import that a caller would
    not load anyway, so a function-level import would only hide an arrow. Only cli/ and
    apps/ defer them, so that ``tdo-mj --help`` and each command load what they run. (A
    function may still import an optional third-party package — matplotlib, scipy's
    optimisers — where it uses it.)"""
    lower = [f for f in sorted(PACKAGE.rglob("*.py"))
             if f.relative_to(PACKAGE).parts[0] not in LAZY_OK]
    assert [u for f in lower for u in _function_level_own_imports(f)] == []
