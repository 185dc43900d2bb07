"""The command-line entry `python -m vatcmr_train STAGE`: its stage list, an unknown
stage, the rest of the command line reaching the stage's main, and the configuration
read from the environment at the entry rather than at import."""
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from vatcmr_train import __main__ as entry
from vatcmr_train import config

ONNX = Path(__file__).resolve().parents[1]


def test_help_lists_every_stage_and_every_stage_module_has_a_main():
    out = subprocess.run([sys.executable, "-m", "vatcmr_train", "--help"], capture_output=True, text=True, cwd=ONNX)
    assert out.returncode == 0
    lines = out.stdout.splitlines()
    for stage, line in entry.STAGES.items():
        assert any(l.split()[:1] == [stage] and line in l for l in lines), stage
    # every stage's module has a main(argv), and no other module of the package has one
    mods = {p.stem for p in (ONNX / "vatcmr_train").glob("*.py")} - {"__init__", "__main__"}
    with_main = {m for m in mods if "\ndef main(" in (ONNX / "vatcmr_train" / f"{m}.py").read_text()}
    assert with_main == set(entry.STAGES)


def test_an_unknown_stage_is_an_error_with_exit_code_2():
    out = subprocess.run([sys.executable, "-m", "vatcmr_train", "no_such_stage", "--x"], capture_output=True,
                         text=True, cwd=ONNX)
    assert out.returncode == 2
    assert "unknown stage 'no_such_stage'" in out.stderr and "ow_bench" in out.stderr
    assert entry.main([]) == 2


def test_a_stage_gets_the_rest_of_the_command_line(monkeypatch):
    seen = []
    mod = importlib.import_module("vatcmr_train.ow_report")
    monkeypatch.setattr(mod, "main", lambda argv: seen.append(argv))
    assert entry.main(["ow_report", "--a", "b", "--help"]) == 0
    assert seen == [["--a", "b", "--help"]]


def test_the_environment_is_read_at_the_entry_not_at_import(monkeypatch, tmp_path):
    monkeypatch.setattr(config, "_current", None)
    monkeypatch.setenv("VAT_CMR_RUNS", str(tmp_path / "runs"))
    monkeypatch.setenv("VAT_CMR_OW_TAG", "g100")
    monkeypatch.setenv("VAT_CMR_OW_PRESET", "robot-spectral")
    monkeypatch.setattr(importlib.import_module("vatcmr_train.ow_report"), "main", lambda argv: None)
    entry.main(["ow_report"])
    monkeypatch.setenv("VAT_CMR_OW_TAG", "c100")   # after the entry: not seen
    from vatcmr_train import ow_bench
    c = config.current()
    assert (c.runs, c.ow.tag, c.ow.preset.name) == (tmp_path / "runs", "g100", "robot-spectral")
    assert ow_bench.TAG == "g100" and ow_bench.RUN_PREFIX == "g100_spectral_"
    assert ow_bench.root() == tmp_path / "runs" / "ow_g100_spectral" and ow_bench.root().is_dir()
    # the defaults: the same variables unset
    for v in ("VAT_CMR_RUNS", "VAT_CMR_OW_TAG", "VAT_CMR_OW_PRESET", "VAT_CMR_THREADS"):
        monkeypatch.delenv(v, raising=False)
    monkeypatch.setenv("VAT_CMR_CACHE", str(tmp_path / "cache"))
    d = config.from_env()
    assert (d.runs, d.ow.tag, d.ow.preset_name, d.threads) == (tmp_path / "cache" / "runs", "gc150", "robot", 1)
    assert d.ow.data == tmp_path / "cache" / "data" / "protocol"
    monkeypatch.setenv("VAT_CMR_OW_PRESET", "robot-fast")
    with pytest.raises(SystemExit, match="VAT_CMR_OW_PRESET=robot-fast: no such preset"):
        config.from_env().ow.preset
