"""Chapter 6's tables and learning curves regenerated from the kept results files, into the results page.

    python -m drake_manip.rl.chapter6_tables [--manifest results/chapter6.yaml] [--doc docs/results.md]
        [--figures docs/figures] [--root .] [--check]
The manifest names, per table row, its results file(s) and the dissertation's figures; every
number in a table is computed here from the runs those files hold (drake_manip.rl.metrics), and a
row whose files do not exist yet reads "not run". The tables replace what lies between the
markers ``<!-- chapter6:begin -->`` and ``<!-- chapter6:end -->`` of the page (a "Chapter 6"
section with them is appended the first time); the rest of the page is left as it is, so running
the command twice changes nothing. Learning curves (the trainer's ``learning_curve.csv``) are
plotted into the figures folder. ``--check`` writes nothing and fails if the page is out of date.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from drake_manip.rl.metrics import EpisodeLog, summarize

BEGIN, END = "<!-- chapter6:begin -->", "<!-- chapter6:end -->"
SECTION = "## Chapter 6 tables"
NOT_RUN = "not run"
#: Table kinds of the manifest and the rows they read.
KINDS = ("tasks", "arrangements", "architectures", "curves")
#: Tasks whose ideal number of actions is one pick per object: a completed run's objects that were
#: not picked left the workspace some other way (pushed off, or ejected by the contact solve).
PICK_PER_OBJECT = ("clutter", "arrangements")


class ManifestError(ValueError):
    """A manifest or results file that does not hold what the tables need (names file and field)."""


@dataclass(frozen=True)
class Results:
    """One evaluation: its header fields and its runs (a pooled row concatenates the runs)."""

    header: dict
    runs: list[dict]
    complete: bool


def percent(value: float | None) -> str:
    """A fraction as a percentage with one decimal; "–" for an undefined metric (NaN, or null in JSON)."""
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{100 * value:.1f} %"


def read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ManifestError(f"{path}: not JSON ({e})") from None


def load_results(root: Path, files: list[str], expect: dict) -> Results | None:
    """The runs of ``files`` (None when any is missing: the row was not run), each file's header
    checked against ``expect`` (e.g. task, goal_height, align_picks)."""
    if not files or not all((root / f).exists() for f in files):
        return None
    headers, runs, complete = [], [], True
    for f in files:
        data = read_json(root / f)
        if "runs" not in data or "task" not in data:
            raise ManifestError(f"{f}: not a training/evaluate_romannet.py results file (no 'runs' or 'task' field)")
        for key, want in expect.items():
            if data.get(key) != want:
                raise ManifestError(f"{f}: field {key!r} is {data.get(key)!r}, the manifest expects {want!r}")
        headers.append(data)
        runs += data["runs"]
        complete &= bool(data.get("complete", False))
    return Results(headers[0], runs, complete)


def run_figures(runs: list[dict], task: str) -> dict:
    """summarize() of the runs plus the pick attempts its pick success is over (the completed runs'),
    and the per-run counts beside the efficiency: objects ejected per run, and (pick-per-object
    tasks) objects that left the workspace unpicked per completed run."""
    logs = [EpisodeLog.from_dict(r) for r in runs]
    s = summarize(logs)
    done = [log for log in logs if log.completed]
    s["completed_picks"] = sum(log.picks for log in done)
    s["ejected_per_run"] = s["objects_ejected"] / len(logs) if logs else math.nan
    s["unpicked_per_completed_run"] = (sum(log.ideal_actions - log.successful_picks for log in done) / len(done)
                                       if done and task in PICK_PER_OBJECT else outside_bins_per_run(done))
    return s


def outside_bins_per_run(done: list[EpisodeLog]) -> float:
    """Suction's counterpart of "left unpicked": objects outside both bins at the end, per completed
    run (NaN where the runs do not record it: files written before the env counted them)."""
    counts = [log.outside_bins for log in done]
    return sum(counts) / len(counts) if counts and None not in counts else math.nan


def _number(value: float, digits: int = 2) -> str:
    """A count per run with two decimals; "–" where it is undefined."""
    return "–" if math.isnan(value) else f"{value:.{digits}f}"


def _files(results: Results | None, files: list[str]) -> str:
    """The row's files as code, saying when an evaluation is still running (not "complete")."""
    names = ", ".join(f"`{f}`" for f in files) if files else "(no evaluation named yet)"
    if results is not None and not results.complete:
        names += f" (partial: {len(results.runs)} runs so far)"
    return names


TASK_COLUMNS = ["row", "completed", "pick success", "action efficiency", "left unpicked / completed run",
                "ejected / run", "dissertation", "file"]


def task_row(label: str, results: Results | None, files: list[str], dissertation: str) -> list[str]:
    """One row of TASK_COLUMNS: our figures from the runs, or "not run"."""
    if results is None:
        return [label, NOT_RUN, "", "", "", "", dissertation, _files(None, files)]
    s = run_figures(results.runs, results.header["task"])
    return [label, f"{s['completed']}/{s['runs']}", f"{percent(s['pick_success'])} ({s['completed_picks']} picks)",
            percent(s["action_efficiency"]), _number(s["unpicked_per_completed_run"]), _number(s["ejected_per_run"]),
            dissertation, _files(results, files)]


def arrangement_rows(label: str, results: Results | None, files: list[str], dissertation: str) -> list[list[str]]:
    """A row per case found in the runs, then one over all cases."""
    if results is None:
        return [[label, NOT_RUN, "", "", "", "", "", dissertation, _files(None, files)]]
    by_case = {case: run_figures([r for r in results.runs if r["case"] == case], "arrangements")
               for case in sorted({r["case"] for r in results.runs})}
    overall = run_figures(results.runs, "arrangements")
    fully = sum(s["completion_rate"] == 1.0 for s in by_case.values())
    rows = [[f"{label}: case {case}", f"{s['completed']}/{s['runs']}", "", percent(s["completion_rate"]),
             percent(s["action_efficiency"]), _number(s["unpicked_per_completed_run"]), _number(s["ejected_per_run"]),
             "", ""] for case, s in by_case.items()]
    rows.append([f"{label}: all cases", f"{overall['completed']}/{overall['runs']}", f"{fully} of {len(by_case)}",
                 percent(overall["completion_rate"]), percent(overall["action_efficiency"]),
                 _number(overall["unpicked_per_completed_run"]), _number(overall["ejected_per_run"]), dissertation,
                 _files(results, files)])
    return rows


ARRANGEMENT_COLUMNS = ["row", "completed", "cases fully completed", "completion", "action efficiency",
                       "left unpicked / completed run", "ejected / run", "dissertation", "file"]


def architecture_rows(root: Path, table: dict, figures: Path, doc: Path, write: bool) -> tuple[list[str], list[list[str]], str]:
    """Parameters and Q-map time per network from benchmarks/romannet_architectures.py's JSON, and
    their bar plot when the table names one."""
    file = table["file"]
    path = root / file
    if not path.exists():
        return ["network", "parameters", "Q-map time", "file"], [[NOT_RUN, "", "", f"`{file}`"]], ""
    data = read_json(path)
    rows = data.get("rows")
    if not rows:
        raise ManifestError(f"{file}: no 'rows' (expected benchmarks/romannet_architectures.py output)")
    threads = sorted({r["threads"] for r in rows})
    columns = ["network", "parameters", "× RoManNet"] + [c for n in threads for c in
                                                           (f"Q map, {n} thread{'s' * (n > 1)} (median, min–max)", "× RoManNet")]
    nets = {name: {r["threads"]: r for r in rows if r["network"] == name} for name in dict.fromkeys(r["network"] for r in rows)}
    table_rows = []
    for name, mine in nets.items():
        first = mine[threads[0]]
        cells = [name, f"{first['parameters']:,}", f"{first['parameters_vs_romannet']:.1f}"]
        for n in threads:
            r = mine.get(n)
            cells += ([f"{r['median_s']:.3g} s ({r['min_s']:.3g}–{r['max_s']:.3g})", f"{r['time_vs_romannet']:.3g}"]
                      if r else ["", ""])
        table_rows.append(cells)
    notes = data.get("notes") or {}
    load = [notes.get(f"load_average_1_5_15_{when}") for when in ("before", "after")]
    where = f"file: `{file}`" + (f"; load average (1 min) {load[0][0]:.1f} before, {load[1][0]:.1f} after" if all(load) else "")
    table_rows.append([where] + [""] * (len(columns) - 1))
    image = ""
    if table.get("plot"):
        png = figures / table["plot"]
        if write:
            plot_architectures(nets, threads, png, table["title"])
        image = f"\n\n![{table['title']}]({os.path.relpath(png, doc.parent)})"
    return columns, table_rows, image


def plot_architectures(nets: dict[str, dict[int, dict]], threads: list[int], png: Path, title: str) -> None:
    """Two bar panels: parameters (millions) and median Q-map time (log scale) per thread count."""
    plt = _pyplot()
    names = list(nets)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    axes[0].barh(names, [nets[n][threads[0]]["parameters"] / 1e6 for n in names])
    axes[0].set(xlabel="parameters (millions)")
    height = 0.8 / len(threads)
    for k, t in enumerate(threads):
        axes[1].barh([i + k * height for i in range(len(names))],
                     [nets[n][t]["median_s"] if t in nets[n] else 0 for n in names], height=height,
                     label=f"{t} thread{'s' * (t > 1)}")
    axes[1].set(xscale="log", xlabel="one Q-map computation, median (s)", yticks=range(len(names)), yticklabels=[])
    axes[1].legend(loc="lower right", fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3, axis="x")
    _save(fig, plt, png, title)


def read_curve(path: Path) -> dict[str, list[float]]:
    """The trainer's learning_curve.csv: iteration, action_success, action_efficiency."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        want = ["iteration", "action_success", "action_efficiency"]
        if reader.fieldnames != want:
            raise ManifestError(f"{path}: columns {reader.fieldnames}, expected {want} (the trainer's learning_curve.csv)")
        rows = list(reader)
    return {k: [float(r[k]) for r in rows] for k in want}


def curve_rows(root: Path, table: dict, figures: Path, doc: Path, write: bool) -> tuple[list[str], list[list[str]], str]:
    """A row per learning curve (its final rolling values) and the plot of those that exist."""
    curves, rows = {}, []
    for row in table["rows"]:
        file = row.get("file")
        if file and (root / file).exists():
            c = curves[row["label"]] = read_curve(root / file)
            last = len(c["iteration"]) - 1
            rows.append([row["label"], f"{int(c['iteration'][last]):,}", percent(c["action_success"][last]),
                         percent(c["action_efficiency"][last]), f"`{file}`"])
        else:
            rows.append([row["label"], NOT_RUN, "", "", f"`{file}`" if file else "(no training run named yet)"])
    image = ""
    if curves:
        png = figures / table["plot"]
        if write:
            plot_curves(curves, png, table["title"])
        image = f"\n\n![{table['title']}]({os.path.relpath(png, doc.parent)})"
    return ["ablation", "iterations", "final action success", "final action efficiency", "file"], rows, image


def plot_curves(curves: dict[str, dict[str, list[float]]], png: Path, title: str) -> None:
    """Two panels, action success and action efficiency against iterations, a line per curve."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
    for ax, key, name in zip(axes, ("action_success", "action_efficiency"), ("action success", "action efficiency")):
        for label, c in curves.items():
            ax.plot(c["iteration"], c[key], label=label)
        ax.set(xlabel="training iteration", ylabel=f"rolling mean {name}", ylim=(0, 1.05), title=name)
        ax.grid(alpha=0.3)
    axes[1].legend(loc="lower right", fontsize=8)
    _save(fig, plt, png, title)


def _pyplot():
    """matplotlib's pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, plt, png: Path, title: str) -> None:
    """Title, lay out and write ``fig`` to ``png`` atomically, then close it."""
    fig.suptitle(title)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    tmp = png.with_name("tmp-" + png.name)
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, png)


def markdown_table(columns: list[str], rows: list[list[str]]) -> str:
    """A Markdown table of string cells."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(cells) + " |" for cells in rows])


def _check_table(table: dict, index: int) -> None:
    for key in ("id", "title", "kind"):
        if key not in table:
            raise ManifestError(f"manifest table {index + 1}: missing field {key!r}")
    if table["kind"] not in KINDS:
        raise ManifestError(f"manifest table {table['id']}: kind {table['kind']!r}, expected one of {KINDS}")


def render(manifest: dict, root: Path, figures: Path, doc: Path, write: bool) -> str:
    """The generated section's body: a heading, note and table per manifest table."""
    parts = [f"Generated by `python -m drake_manip.rl.chapter6_tables` from `{manifest.get('source', 'results/chapter6.yaml')}` "
             "and the files it names; edit those, not this section. \"Left unpicked\" counts, per completed "
             "clutter or arrangements run, the objects that left the workspace without a successful pick "
             "(ideal actions − successful picks: pushed off, or ejected by the contact solve); each such object "
             "lifts the action efficiency, which can pass 100 %. For suction bin picking the column counts "
             "the objects lying outside both bins at the end (dropped by a failed place), which the transfers "
             "leave out in the same way. \"Ejected\" is the contact-solve part of it, per run."]
    for i, table in enumerate(manifest.get("tables") or []):
        _check_table(table, i)
        head = f"### {table['id']}: {table['title']}"
        note = f"\n\n{table['note'].strip()}" if table.get("note") else ""
        image = ""
        if table["kind"] == "architectures":
            columns, rows, image = architecture_rows(root, table, figures, doc, write)
        elif table["kind"] == "curves":
            columns, rows, image = curve_rows(root, table, figures, doc, write)
        else:
            columns = TASK_COLUMNS if table["kind"] == "tasks" else ARRANGEMENT_COLUMNS
            columns = [c if c != "dissertation" else table.get("dissertation_heading", c) for c in columns]
            rows = []
            for row in table.get("rows") or []:
                files = list(row.get("files") or [])
                results = load_results(root, files, dict(row.get("expect") or {}))
                make = task_row if table["kind"] == "tasks" else arrangement_rows
                made = make(row["label"], results, files, str(row.get("dissertation", "")))
                rows += [made] if table["kind"] == "tasks" else made
        parts.append(f"{head}{note}\n\n{markdown_table(columns, rows)}{image}")
    return "\n\n".join(parts)


def updated_page(page: str, body: str) -> str:
    """``page`` with ``body`` between the markers (a new section at its end when it has none)."""
    block = f"{BEGIN}\n{body}\n{END}"
    if BEGIN in page and END in page and page.index(BEGIN) < page.index(END):
        return page[:page.index(BEGIN)] + block + page[page.index(END) + len(END):]
    if BEGIN in page or END in page:
        raise ManifestError(f"the page has one chapter-6 marker without the other (expected {BEGIN} ... {END})")
    return page.rstrip("\n") + f"\n\n{SECTION}\n\n{block}\n"


def load_manifest(path: Path) -> dict:
    """The YAML manifest, checked to hold a list of tables."""
    try:
        manifest = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise ManifestError(f"{path}: cannot read the manifest ({e})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("tables"), list):
        raise ManifestError(f"{path}: expected a mapping with a 'tables' list")
    return manifest


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--root", type=Path, default=Path("."), help="repository root the manifest's paths are relative to")
    p.add_argument("--manifest", type=Path, help="default: ROOT/results/chapter6.yaml")
    p.add_argument("--doc", type=Path, help="the results page (default: ROOT/docs/results.md)")
    p.add_argument("--figures", type=Path, help="folder of the plots (default: ROOT/docs/figures)")
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 when the page is out of date")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    root = args.root
    manifest_path = args.manifest or root / "results" / "chapter6.yaml"
    doc = args.doc or root / "docs" / "results.md"
    figures = args.figures or root / "docs" / "figures"
    try:
        manifest = load_manifest(manifest_path)
        manifest.setdefault("source", os.path.relpath(manifest_path, root))
        page = doc.read_text() if doc.exists() else "# Results\n"
        new = updated_page(page, render(manifest, root, figures, doc, write=not args.check))
    except ManifestError as e:
        raise SystemExit(str(e)) from None
    if args.check:
        if new != page:
            print(f"{doc} is out of date: run python -m drake_manip.rl.chapter6_tables", file=sys.stderr)
            return 1
        print(f"{doc} is up to date")
        return 0
    if new != page:
        doc.write_text(new)
    print(f"wrote the chapter-6 section of {doc}" if new != page else f"{doc} unchanged")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
