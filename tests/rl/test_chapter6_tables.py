"""Tests of the chapter-6 tables command: numbers from the runs of fixture results files, "not run"
for missing ones, the page outside the markers untouched, idempotence, plots of learning curves."""

import json

import pytest
import yaml

from drake_manip.rl.chapter6_tables import BEGIN, END, main
from drake_manip.rl.metrics import EpisodeLog, summarize

HAND_WRITTEN = "# Results\n\nHand-written text that must stay.\n\n## Speed\n\nMore of it.\n"


def run(ideal, steps, done="task_done", ejected=0, case=None, index=0, outside_bins=None) -> dict:
    log = EpisodeLog(ideal, [p for p, _ in steps], [s for _, s in steps], done, ejected=ejected,
                     outside_bins=outside_bins)
    return {"case": case, "run": index, **log.to_dict()}


def write_results(path, task, runs, **header):
    """A results file as training/evaluate_romannet.py writes it (header, results, runs)."""
    logs = [EpisodeLog.from_dict(r) for r in runs]
    cases = sorted({r["case"] for r in runs}, key=lambda c: c or 0)
    results = {f"case {c}" if c else task: summarize([log for log, r in zip(logs, runs) if r["case"] == c]) for c in cases}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"weights": "w.safetensors", "task": task, "runs_per_case": len(runs), "seed": 0,
                                **header, "complete": True, "runs_finished": len(runs), "results": results,
                                "runs": runs}))


@pytest.fixture
def repo(tmp_path):
    """A repository root with a manifest, two evaluations, a learning curve and a hand-written page."""
    clutter = [run(3, [("pick", True), ("pick", False), ("pick", True), ("pick", True)], index=0),
               run(3, [("push", True), ("pick", True), ("pick", True)], index=1, ejected=1),  # one block left unpicked
               run(3, [("pick", False)] * 10, done="max_failed_attempts", index=2)]
    write_results(tmp_path / "results/clutter.json", "clutter", clutter, num_objects=3)
    arrangements = [run(2, [("pick", True), ("pick", True)], case=1, index=0),
                    run(2, [("pick", True), ("pick", False), ("pick", True)], case=1, index=1),
                    run(3, [("pick", False)] * 10, done="max_failed_attempts", case=2, index=0),
                    run(3, [("pick", True)] * 2, case=2, index=1)]  # one block left unpicked: 150 %
    write_results(tmp_path / "results/arrangements.json", "arrangements", arrangements, num_objects=None)
    transfer = [("pick", True), ("place", True)]
    dropped = [("pick", True), ("place", False)]
    write_results(tmp_path / "results/suction.json", "suction",
                  [run(4, transfer * 2, index=0, outside_bins=0), run(4, dropped + transfer, index=1, outside_bins=1)],
                  num_objects=1)
    write_results(tmp_path / "results/suction_old.json", "suction", [run(4, transfer * 2, index=0)], num_objects=1)
    curve = tmp_path / "results/ablations/a/learning_curve.csv"
    curve.parent.mkdir(parents=True)
    curve.write_text("iteration,action_success,action_efficiency\n1,0.0,0.0\n2,0.5,0.25\n3,0.666667,0.5\n")
    manifest = {"tables": [
        {"id": "Table 6.1", "title": "clutter", "kind": "tasks", "rows": [
            {"label": "toy blocks", "files": ["results/clutter.json"], "expect": {"task": "clutter"},
             "dissertation": "100 / 96.2 / 94.6"},
            {"label": "adversarial", "files": ["results/missing.json"]}]},
        {"id": "Table 6.4", "title": "suction", "kind": "tasks", "rows": [
            {"label": "bins", "files": ["results/suction.json"]},
            {"label": "bins, before the count", "files": ["results/suction_old.json"]}]},
        {"id": "Table 6.2", "title": "arrangements", "kind": "arrangements", "rows": [
            {"label": "RoManNet", "files": ["results/arrangements.json"]}]},
        {"id": "Figure 6.11b", "title": "curves", "kind": "curves", "plot": "curves.png", "rows": [
            {"label": "TPG + LAE", "file": "results/ablations/a/learning_curve.csv"},
            {"label": "TP + LAE", "file": "results/ablations/b/learning_curve.csv"}]},
        {"id": "Figure 6.11a", "title": "sizes", "kind": "architectures", "file": "benchmarks/results/arch.json",
         "plot": "arch.png"}]}
    bench = [{"network": name, "threads": n, "parameters": params, "parameters_vs_romannet": params / 1000,
              "median_s": s * n_scale, "min_s": 0.9 * s * n_scale, "max_s": 1.2 * s * n_scale,
              "time_vs_romannet": s / 0.05, "repeats": 3, "q_map": ""}
             for n, n_scale in ((1, 1.0), (2, 0.6)) for name, params, s in (("RoManNet", 1000, 0.05), ("VPG", 28000, 10.0))]
    (tmp_path / "benchmarks/results").mkdir(parents=True)
    (tmp_path / "benchmarks/results/arch.json").write_text(json.dumps({"benchmark": "romannet_architectures", "rows": bench}))
    (tmp_path / "results/chapter6.yaml").write_text(yaml.safe_dump(manifest))
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs/results.md").write_text(HAND_WRITTEN)
    return tmp_path


def section(root) -> str:
    page = (root / "docs/results.md").read_text()
    return page[page.index(BEGIN):page.index(END)]


def row(text: str, label: str) -> list[str]:
    line = next(line for line in text.splitlines() if line.startswith(f"| {label} |"))
    return [cell.strip() for cell in line.strip("|").split("|")]


def test_tables_are_computed_from_the_runs_and_missing_files_are_not_run(repo):
    assert main(["--root", str(repo)]) == 0
    page = (repo / "docs/results.md").read_text()
    assert page.startswith(HAND_WRITTEN.rstrip("\n")) and "## Chapter 6 tables" in page
    text = section(repo)
    # 2 of 3 completed; picks over completed runs 5/6; efficiency mean(3/4, 3/3); unpicked (3-3 + 3-2)/2; ejected 1/3
    assert row(text, "toy blocks") == ["toy blocks", "2/3", "83.3 % (6 picks)", "87.5 %", "0.50", "0.33",
                                       "100 / 96.2 / 94.6", "`results/clutter.json`"]
    assert row(text, "adversarial")[1] == "not run"
    # suction: the column counts the objects left outside both bins, "–" where a file does not record them
    assert row(text, "bins")[1:5] == ["2/2", "100.0 % (4 picks)", "100.0 %", "0.50"]
    assert row(text, "bins, before the count")[4] == "–"
    assert row(text, "RoManNet: case 1")[1:5] == ["2/2", "", "100.0 %", "83.3 %"]
    assert row(text, "RoManNet: case 2")[1:5] == ["1/2", "", "50.0 %", "150.0 %"]
    assert row(text, "RoManNet: all cases")[1:6] == ["3/4", "1 of 2", "75.0 %", "105.6 %", "0.33"]
    assert row(text, "TPG + LAE")[1:4] == ["3", "66.7 %", "50.0 %"] and row(text, "TP + LAE")[1] == "not run"
    assert (repo / "docs/figures/curves.png").stat().st_size > 0 and "![curves](figures/curves.png)" in text
    assert row(text, "VPG") == ["VPG", "28,000", "28.0", "10 s (9–12)", "200", "6 s (5.4–7.2)", "200"]
    assert (repo / "docs/figures/arch.png").stat().st_size > 0


def test_rerun_changes_nothing_and_a_changed_fixture_changes_the_table(repo, capsys):
    main(["--root", str(repo)])
    before = (repo / "docs/results.md").read_text()
    assert main(["--root", str(repo)]) == 0 and (repo / "docs/results.md").read_text() == before
    assert main(["--root", str(repo), "--check"]) == 0
    data = json.loads((repo / "results/clutter.json").read_text())
    data["runs"][0]["successes"][1] = True  # the failed pick of run 1 now succeeded
    (repo / "results/clutter.json").write_text(json.dumps(data))
    assert main(["--root", str(repo), "--check"]) == 1 and "out of date" in capsys.readouterr().err
    main(["--root", str(repo)])
    assert row(section(repo), "toy blocks")[2] == "100.0 % (6 picks)"
    assert (repo / "docs/results.md").read_text().count(BEGIN) == 1


def test_a_file_that_is_not_what_the_manifest_expects_is_named(repo):
    manifest = yaml.safe_load((repo / "results/chapter6.yaml").read_text())
    manifest["tables"][0]["rows"][0]["expect"] = {"task": "stacking"}
    (repo / "results/chapter6.yaml").write_text(yaml.safe_dump(manifest))
    with pytest.raises(SystemExit, match="results/clutter.json: field 'task' is 'clutter', the manifest expects 'stacking'"):
        main(["--root", str(repo)])
    (repo / "results/chapter6.yaml").write_text("tables: 3\n")
    with pytest.raises(SystemExit, match="expected a mapping with a 'tables' list"):
        main(["--root", str(repo)])


def test_help_names_the_command(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0 and "--manifest" in capsys.readouterr().out
