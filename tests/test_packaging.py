"""The package ships what it needs: every subpackage, the models, rig data and samples."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_every_subpackage_is_listed_in_pyproject() -> None:
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())
                 ["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for p in (ROOT / "mocapnet_total").rglob("__init__.py")}
    assert found <= listed, f"add to pyproject.toml: {sorted(found - listed)}"


def test_shipped_data_is_importable_as_package_resources() -> None:
    face = resources.files("mocapnet_total.face")
    assert face.joinpath("rig_data.json").is_file()
    models = resources.files("mocapnet_total.face.models")
    for region in ("reye", "mouth", "head"):
        assert models.joinpath(f"{region}.onnx").is_file()
        assert models.joinpath(f"{region}.int8.onnx").is_file()  # the default precision
        assert models.joinpath(f"{region}.json").is_file()
    samples = resources.files("mocapnet_total.samples").joinpath("landmarks")
    assert samples.joinpath("WolfgangLanger_Pexels.jsonl.gz").is_file()
    assert resources.files("mocapnet_total").joinpath("default_armature.json").is_file()


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    commands = [line for line in readme.splitlines()
                if line.startswith("python3 -m venv") and "pytest" in line]
    assert len(commands) == 1
    assert commands[0] in ci.splitlines()
