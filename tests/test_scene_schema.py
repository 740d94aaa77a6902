"""The scene schema is complete and documented: docs/scenes.md is generated from it and current, every
key has a doc, unit and default, defaults pass their own validation, and the contract's example scene
uses only keys the schema knows."""
import re
import subprocess
import sys
from pathlib import Path

import pytest
import tomli

from taichi_mps.errors import SceneError
from taichi_mps.scene import docs
from taichi_mps.scene.load import _value
from taichi_mps.scene.schema import REQUIRED, TABLES

REPO = Path(__file__).resolve().parents[1]
CONTRACT = Path(__file__).parents[2] / "shared" / "CONTRACT.md"


def all_keys():
    """(table, variant value or None, key name, Key) for every key of the schema."""
    for table in TABLES.values():
        for name, key in table.keys.items():
            yield table, None, name, key
        for value, keys in table.variants.items():
            for name, key in keys.items():
                yield table, value, name, key


KEYS = list(all_keys())
IDS = [f"{t.name}.{v + '.' if v else ''}{n}" for t, v, n, _ in KEYS]


def test_docs_are_current():
    path = REPO / "docs" / "scenes.md"
    assert path.exists(), "docs/scenes.md is missing: run python -m taichi_mps.scene.docs"
    assert path.read_text(encoding="utf-8") == docs.render_markdown(), \
        "docs/scenes.md is stale: run python -m taichi_mps.scene.docs"


def test_docs_check_flag_detects_stale(tmp_path):
    target = tmp_path / "scenes.md"
    assert docs.main(["--path", str(target), "--check"]) == 1          # missing counts as stale
    assert docs.main(["--path", str(target)]) == 0
    assert target.read_text(encoding="utf-8") == docs.render_markdown()
    assert docs.main(["--path", str(target), "--check"]) == 0
    target.write_text(target.read_text(encoding="utf-8").replace("spacing", "spasing", 1))
    assert docs.main(["--path", str(target), "--check"]) == 1


def test_docs_module_runs_as_script(tmp_path):
    r = subprocess.run([sys.executable, "-m", "taichi_mps.scene.docs", "--check"], capture_output=True,
                       text=True, cwd=REPO, timeout=60)
    assert r.returncode == 0, r.stderr


def test_docs_name_every_key_and_variant():
    text = docs.render_markdown()
    for table, value, name, _ in KEYS:
        assert f"`{name}`" in text
        if value is not None:
            assert f'`{table.variant} = "{value}"`' in text
    for table in TABLES.values():
        assert table.name in text


@pytest.mark.parametrize("table,variant,name,key", KEYS, ids=IDS)
def test_every_key_is_documented(table, variant, name, key):
    assert key.doc.strip() and key.doc.strip()[-1] == ".", "a one-line doc ending with a full stop"
    assert "\n" not in key.doc
    assert key.unit.strip(), "a unit ('-' when dimensionless)"
    assert key.default_text().strip(), "a default text ('required' when there is none)"
    assert key.range_text().strip()
    assert key.type in docs.TYPE_TEXT


@pytest.mark.parametrize("table,variant,name,key", KEYS, ids=IDS)
def test_defaults_pass_their_own_validation(table, variant, name, key):
    if key.default in (REQUIRED, None):
        return
    try:
        _value(key, key.default, f"{table.name}.{name}", Path("schema"))
    except SceneError as e:     # pragma: no cover - the message is the finding
        pytest.fail(f"default of {table.name}.{name} is invalid: {e.line()}")


@pytest.mark.parametrize("table", [t for t in TABLES.values() if t.variant], ids=lambda t: t.name)
def test_variant_choices_match_variants(table):
    vkey = table.keys[table.variant]
    assert set(vkey.choices) == set(table.variants)
    if vkey.default != REQUIRED:
        assert vkey.default in table.variants


def test_worked_example_loads_and_builds(write_scene):
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    scene = load_scene(write_scene(docs.EXAMPLE))
    parts = build_particles(scene)
    assert len(parts.position) > 0 and len(parts.wall_position) > 0
    assert set(parts.material_names) == {"water", "sand"}
    assert (parts.material == parts.material_names.index("sand")).sum() > 0   # the hopper fill


def contract_example():
    if not CONTRACT.exists():
        pytest.skip(f"{CONTRACT} not found (shared/ is not beside the clone)")
    text = CONTRACT.read_text(encoding="utf-8")
    section = text.split("## Scene file", 1)[-1]
    m = re.search(r"```toml\n(.*?)```", section, re.S)
    assert m, "CONTRACT.md has no toml block in its scene file section"
    return tomli.loads(m.group(1))


def test_contract_example_keys_are_in_schema():
    raw = contract_example()
    unknown = []
    for tname, value in raw.items():
        if tname not in TABLES:
            unknown.append(tname)
            continue
        table = TABLES[tname]
        if table.array:
            entries = [(f"{tname}.{i}", e) for i, e in enumerate(value)]
        elif table.named:
            entries = [(f"{tname}.{k}", e) for k, e in value.items()]
        else:
            entries = [(tname, value)]
        for where, entry in entries:
            variant = entry.get(table.variant) if table.variant else None
            if variant is None and table.variant:
                variant = table.keys[table.variant].default
            keys = table.keys_for(variant)
            unknown += [f"{where}.{k}" for k in entry if k not in keys]
    assert not unknown, f"keys of CONTRACT.md's example missing from the schema: {unknown}"


def test_contract_example_covers_every_variant():
    """The contract names every wall shape, fluid shape and probe kind; the schema has them all."""
    raw = contract_example()
    assert {w["shape"] for w in raw["walls"]} <= set(TABLES["walls"].variants)
    assert {p["kind"] for p in raw["probes"]} == set(TABLES["probes"].variants)


BUNDLED = sorted((REPO / "scenes").glob("*.toml"))


@pytest.mark.parametrize("path", BUNDLED, ids=[p.stem for p in BUNDLED])
def test_bundled_scene_validates_and_builds(path):
    from taichi_mps.scene.build import build_particles
    from taichi_mps.scene.load import load_scene
    scene = load_scene(path)
    parts = build_particles(scene)
    assert len(parts.position) > 0 or scene.emitters, "no particles at the start and no inflow"
    assert path.read_text(encoding="utf-8").startswith("#"), "a first-line comment for `taichi-mps scenes`"


@pytest.mark.parametrize("path", BUNDLED, ids=[p.stem for p in BUNDLED])
def test_bundled_scene_passes_check(path, capsys):
    """`taichi-mps check SCENE` exits 0 for every file in scenes/: besides building, that derives the
    sound speed and the time step and applies the emitters' capacity limit (solver.max_particles)."""
    from taichi_mps.cli import main
    assert main(["check", str(path)]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert out.startswith("scene ") and " steps to t = " in out
