"""onnx/results/ regeneration: the table notes live in the code, and a run
without the ablation cells leaves Tables II and III as they are."""
from pathlib import Path

from vatcmr_train import results

RESULTS = Path(__file__).resolve().parents[1] / "results"


def _note(name):
    return (RESULTS / name).read_text().rstrip("\n").split("\n\n")[-1]


def test_the_committed_notes_are_the_ones_the_commands_write():
    assert _note("table1.md") == results.T1_NOTE
    assert _note("table2.md") == _note("table3.md") == results.T23_NOTE


def _stub_tables(monkeypatch):
    """results.main with every table function and run loader replaced by a marker."""
    monkeypatch.setattr(results, "load_result", lambda run: {"args": {"run": run}})
    monkeypatch.setattr(results, "table1", lambda *a: ([], ["| table one |"]))
    monkeypatch.setattr(results, "table2", lambda t2: ([], ["| table two |"]))
    monkeypatch.setattr(results, "table3", lambda t2, t3c: ([], ["| table three |"], {}, "val", {}))


def test_without_ablation_runs_tables_two_and_three_are_left_alone(monkeypatch, tmp_path):
    _stub_tables(monkeypatch)
    (tmp_path / "table2.md").write_text("committed\n")
    base = ["--head", "h", "--baselines", str(tmp_path / "none.json"), "--out", str(tmp_path), "--no-plots"]
    results.main(base)
    assert (tmp_path / "table1.md").read_text() == "# Table I: cross-modal retrieval, MAP@5\n\n| table one |\n\n" + results.T1_NOTE + "\n"
    assert (tmp_path / "table2.md").read_text() == "committed\n" and not (tmp_path / "table3.md").exists()
    results.main(base + ["--t2", "audio=t2_audio"])
    assert (tmp_path / "table2.md").read_text().endswith("| table two |\n\n" + results.T23_NOTE + "\n")
    assert (tmp_path / "table3.md").read_text().endswith(results.T23_NOTE + "\n")


def test_table_three_takes_the_dominant_modality_from_validation_scores():
    """Vision wins the touch query on test, audio on validation: the ✓ rows use audio."""
    def run(test, val=None):
        b = {"test": {"touch->vision+audio": {"map_at_5": test}}}
        if val is not None:
            b["val"] = {"touch->vision+audio": {"map_at_5": val}}
        return {"bundles": {"va": b}}
    t2 = {"audio": run(0.70, 0.90), "vision": run(0.80, 0.60), "touch": run(0.60, 0.50), "joint": run(0.40, 0.40)}
    rows, md, best, chosen_on, scores = results.table3(t2, {})
    assert (best["touch"], chosen_on) == ("audio", "val")
    assert scores["touch"] == {"audio": 0.90, "vision": 0.60, "touch": 0.50}   # validation, not test
    dominant_attention = next(r for r in rows if r["attention"] and r["dominant"])
    assert dominant_attention["values"]["touch"] == 0.70       # the test score of the run chosen on validation
    old = {d: {"bundles": {"va": {"test": r["bundles"]["va"]["test"]}}} for d, r in t2.items()}
    assert results.table3(old, {})[2]["touch"] == "vision" and results.table3(old, {})[3] == "test"


def test_without_a_headline_run_table_one_is_left_alone(monkeypatch, tmp_path):
    """run_ablation.sh on a machine without train_default.sh's shipped run writes Tables II and III only."""
    _stub_tables(monkeypatch)
    (tmp_path / "table1.md").write_text("committed\n")
    results.main(["--t2", "audio=t2_audio", "--out", str(tmp_path)])   # plots on: they need the headline run
    assert (tmp_path / "table1.md").read_text() == "committed\n"
    assert not (tmp_path / "table1.json").exists() and not (tmp_path / "val_map_curve.png").exists()
    assert (tmp_path / "table2.md").read_text().endswith("| table two |\n\n" + results.T23_NOTE + "\n")
    assert "on the validation split" in (tmp_path / "table3.md").read_text()
    import pytest
    with pytest.raises(SystemExit, match="nothing to write"):
        results.main(["--out", str(tmp_path)])
