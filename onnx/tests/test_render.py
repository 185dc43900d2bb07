"""The committed tables render from their committed JSON alone, byte for byte:
Tables I-III (`results --from-json`) and the open-world report with its
conditions figure (`ow_report --from-json`), through the renderers the full
pipelines use (onnx/render_tables.sh runs the same check from the shell). A
changed number in the JSON changes the rendered Markdown, so the .md files
are made from the JSON and not copied; and on synthetic per-query results the
open-world report rendered from its written JSON (sorted keys) is the one
rendered from the results."""
import json
import shutil
from pathlib import Path

import pytest

from vatcmr_train import config, ow_report, results

RESULTS = Path(__file__).resolve().parents[1] / "results"
TABLES = ("table1.md", "table2.md", "table3.md")
OW = "open_world_gc150"


@pytest.fixture
def gc150(monkeypatch):
    """The configuration of the committed open-world report (catalogue gc150, preset robot)."""
    monkeypatch.setenv("VAT_CMR_OW_TAG", "gc150")
    monkeypatch.setenv("VAT_CMR_OW_PRESET", "robot")
    monkeypatch.setattr(config, "_current", config.from_env())


def test_tables_one_to_three_render_from_their_json_byte_for_byte(tmp_path):
    results.main(["--from-json", str(RESULTS), "--out", str(tmp_path)])
    for name in TABLES:
        assert (tmp_path / name).read_bytes() == (RESULTS / name).read_bytes(), name
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(TABLES)   # the JSON are inputs, not rewritten


def test_the_open_world_report_renders_from_its_json_byte_for_byte(tmp_path, gc150):
    ow_report.main(["--from-json", "--out", str(tmp_path)])
    for name in (f"{OW}.md", f"{OW}_conditions.png"):
        assert (tmp_path / name).read_bytes() == (RESULTS / name).read_bytes(), name
    assert not (tmp_path / f"{OW}.json").exists()


def test_a_changed_number_in_a_tables_json_changes_its_markdown(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for n in ("table1", "table2", "table3"):
        shutil.copy(RESULTS / f"{n}.json", src)
    t2 = json.loads((src / "table2.json").read_text())
    assert t2["rows"][0]["config"] == "audio->vision+touch" and f"{t2['rows'][0]['audio']:.2f}" == "0.77"
    t2["rows"][0]["audio"] = 0.123
    (src / "table2.json").write_text(json.dumps(t2))
    results.main(["--from-json", str(src), "--out", str(tmp_path)])
    committed, rendered = (RESULTS / "table2.md").read_text(), (tmp_path / "table2.md").read_text()
    assert rendered == committed.replace("| audio | vision+touch | 0.77 |", "| audio | vision+touch | 0.12 |")
    assert rendered != committed


def test_a_changed_number_in_the_open_world_json_changes_its_markdown(tmp_path, gc150):
    rep = json.loads((RESULTS / f"{OW}.json").read_text())
    iv = rep["methods"]["cca"]["val"]["map_at_5_mean"]
    assert f"{iv['value']:.3f}" == "0.088"
    iv["value"] = 0.5
    (tmp_path / f"{OW}.json").write_text(json.dumps(rep))
    out = tmp_path / "out"
    ow_report.main(["--from-json", str(tmp_path / f"{OW}.json"), "--out", str(out)])
    committed, rendered = (RESULTS / f"{OW}.md").read_text(), (out / f"{OW}.md").read_text()
    assert rendered != committed
    assert "| CCA (raw features) | 1 | " in rendered and "| 0.500 [0.068, 0.111] |" in rendered


def test_a_json_of_another_catalogue_is_refused(tmp_path, gc150):
    other = tmp_path / "open_world_g100.json"
    shutil.copy(RESULTS / f"{OW}.json", other)
    with pytest.raises(SystemExit, match="writes open_world_gc150"):
        ow_report.main(["--from-json", str(other), "--out", str(tmp_path)])


def test_any_report_renders_the_same_from_its_json_as_from_its_results(tmp_path, gc150, monkeypatch):
    """Synthetic per-query results for every method (two with identical results, a tie in the
    sorted tables): the JSON main() writes (sorted keys) renders the same Markdown as the report."""
    import zlib

    import numpy as np
    from vatcmr.constants import CONFIGURATIONS
    objs = np.repeat(np.arange(12), 3)
    fields = ("ap_k", "ap_k_ref", "hit_1", "ap", "nearest", "margin")

    def run(name, job, seed):
        name = {"objectfolder_shared": "objectfolder_own"}.get(name, name)
        rng = np.random.default_rng(zlib.crc32(f"{name} {job} {seed}".encode()))
        return ({c: {f: rng.uniform(0, 1, len(objs)) for f in fields} for c in CONFIGURATIONS},
                {"query_labels": objs, "unknown": objs >= 8})
    seeds = lambda n: [0] if n == "cca" else [0, 1, 2]
    sel = {"chosen": {n: len(s) - 1 for n, s in ow_report.METHODS.items()},
           "scores": {n: [{"setting": s, "val_map_at_5_mean": 0.1 * i} for i, s in enumerate(v)]
                      for n, v in ow_report.METHODS.items()}}
    (tmp_path / "selection.json").write_text(json.dumps(sel))
    monkeypatch.setattr(ow_report, "selection_path", lambda: tmp_path / "selection.json")
    monkeypatch.setattr(ow_report, "evaluated_seeds", seeds)
    monkeypatch.setattr(ow_report, "load", lambda n, job: None if (n, job) == ("concat", "test_robot_k5_novel")
                        else [run(n, job, s) for s in seeds(n)])
    monkeypatch.setattr(ow_report, "load_seed", lambda n, job, s: [run(n, job, s)])
    monkeypatch.setattr(ow_report, "figures", lambda rep, out: None)
    monkeypatch.setattr(ow_report, "N_RESAMPLES", 200)   # the AUROC intervals' resamples: fewer, for time
    ow_report.main(["--out", str(tmp_path)])           # the full pipeline's files (.json, .md)
    again = tmp_path / "again"
    ow_report.main(["--from-json", str(tmp_path / f"{OW}.json"), "--out", str(again)])
    assert (again / f"{OW}.md").read_text() == (tmp_path / f"{OW}.md").read_text()
