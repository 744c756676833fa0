"""evaluate: the report `heatseek eval` writes."""

import json
import subprocess

import heatseek
from conftest import POSES


def test_evaluate_equals_the_cli(tmp_path, cli):
    r = heatseek.evaluate(POSES, tmp_path / "py", kinds=[], hks_times=6, eigenpairs=40,
                          jobs=2, progress=False)
    assert (tmp_path / "py" / "report.md").is_file()
    on_disk = json.loads((tmp_path / "py" / "report.json").read_text())
    subprocess.run([cli, "eval", str(POSES), "--out", str(tmp_path / "cli"), "--variants", "none", "--eigenpairs", "40",
                    "-j", "2", "-q"], check=True, capture_output=True)
    theirs = json.loads((tmp_path / "cli" / "report.json").read_text())

    def overall(rep):
        return [(p["title"], m["method"], m["overall"]) for p in rep["protocols"] for m in p["methods"]]

    assert overall(r) == overall(on_disk) == overall(theirs)
    maps = [o["map"] for _, _, o in overall(r)]
    assert maps and all(0.0 <= m <= 1.0 for m in maps)


def test_evaluate_errors(tmp_path):
    import pytest

    with pytest.raises(heatseek.EvalError, match="not a folder"):
        heatseek.evaluate(tmp_path / "missing", tmp_path / "out")
    with pytest.raises(ValueError, match="unknown variant kind"):
        heatseek.evaluate(POSES, tmp_path / "out", kinds=["melt"])
