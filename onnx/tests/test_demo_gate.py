"""Amendment 20's demo gate: the demo transcripts' tallies and the rule read on them."""
import pytest

from vatcmr_train import demo_gate

HEAD = ("enrolling 8 objects of world `graded` (object seed 11), 5 observations each, through /enroll:\n"
        "never enrolled: b, c\n"
        "  t (s)  configuration          true                         retrieved                     verdict    ok  rolling\n")


def line(t, true, got, known, new=False):
    ok = (not known) if new else (known and true == got)
    shown = f"{true} (new)" if new else true
    return (f"{t:>7.1f}  {'touch->vision+audio':<22} {shown:<28} {got:<28} {'known' if known else 'unknown':>8}  "
            f"{'yes' if ok else 'no':>4}  {50:>6.0f}%\n"), ok


def transcript(path, rows):
    """Writes a demo transcript of rows (true, retrieved, known, new) with its accuracy line."""
    body, right = "", 0
    for i, r in enumerate(rows):
        text, ok = line(0.1 + i, *r)
        body, right = body + text, right + ok
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(HEAD + body + f"never-enrolled objects called unknown: 1/2\naccuracy: {right}/{len(rows)} (50%)\n")


def test_a_transcript_is_tallied_by_its_result_lines(tmp_path):
    p = tmp_path / "a.txt"
    # right: a found and known; wrong: a taken for x; wrong: a found but called unknown; right: b called
    # unknown; wrong: c called known
    transcript(p, [("a", "a", True), ("a", "x", True), ("a", "a", False), ("b", "a", False, True), ("c", "a", True, True)])
    assert demo_gate.tally(p) == {"queries": 5, "right": 2, "known_shown": 3, "known_accepted": 2,
                                  "unknown_shown": 2, "unknown_called": 1}


def test_a_transcript_whose_lines_disagree_with_its_accuracy_line_is_refused(tmp_path):
    p = tmp_path / "a.txt"
    transcript(p, [("a", "a", True), ("a", "a", True)])
    p.write_text(p.read_text().replace("accuracy: 2/2", "accuracy: 2/3"))
    with pytest.raises(SystemExit, match="2/2.*2/3"):
        demo_gate.tally(p)
    p.write_text(p.read_text().replace("accuracy: 2/3 (50%)\n", ""))
    with pytest.raises(SystemExit, match="missing"):
        demo_gate.tally(p)


def _groups(tmp_path, name, seed, right_of):
    """Transcripts of groups 0, 10, ...: right_of[g] right answers out of 4 known queries each."""
    for g, right in enumerate(right_of):
        transcript(tmp_path / name / f"seed{seed}_first{10 * g}.txt",
                   [("a", "a" if i < right else "x", True) for i in range(4)])


def test_the_gate_holds_only_where_the_candidate_gives_at_least_the_incumbents_right_answers(tmp_path):
    _groups(tmp_path, "new", 11, [4, 3, 2])
    _groups(tmp_path, "old", 11, [4, 4, 1])
    s = demo_gate.summary(tmp_path, "new", "old")
    assert s["rule"]["groups"] == [0, 10, 20] and "demo_seed" not in s
    assert s["rule"]["measures"]["new"]["right"] == pytest.approx(9 / 12)
    assert s["rule"]["holds"] and s["rule"]["difference"]["value"] == pytest.approx(0.0)
    assert s["rule"]["difference"]["lo"] <= 0 <= s["rule"]["difference"]["hi"]
    assert demo_gate.summary(tmp_path, "old", "new")["rule"]["holds"], "a tie holds either way round"
    # one right answer fewer in one group: the gate fails
    _groups(tmp_path, "worse", 11, [4, 3, 1])
    assert not demo_gate.summary(tmp_path, "worse", "old")["rule"]["holds"]


def test_the_demos_own_seed_is_reported_beside_the_rule_and_never_read_by_it(tmp_path):
    _groups(tmp_path, "new", 11, [4, 4])
    _groups(tmp_path, "old", 11, [3, 4])
    _groups(tmp_path, "new", 9, [1])
    _groups(tmp_path, "old", 9, [4])
    s = demo_gate.summary(tmp_path, "new", "old")
    assert s["rule"]["holds"] and not s["demo_seed"]["holds"]
    assert s["rule"]["seed"] == 11 and s["demo_seed"]["seed"] == 9
    assert any("not read" in l for l in demo_gate.lines(s))


def test_groups_only_one_model_set_ran_are_left_out_and_none_in_common_is_refused(tmp_path):
    _groups(tmp_path, "new", 11, [4, 0])
    _groups(tmp_path, "old", 11, [4])
    assert demo_gate.summary(tmp_path, "new", "old")["rule"]["groups"] == [0]
    with pytest.raises(SystemExit, match="no group"):
        demo_gate.summary(tmp_path, "new", "absent")
