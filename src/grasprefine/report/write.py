"""``grasprefine report RUN_DIR``: ``report.md`` (figures beside it) and a self-contained ``report.html``."""

from __future__ import annotations

import base64
from collections.abc import Sequence
from dataclasses import dataclass, field
from html import escape
from pathlib import Path

from grasprefine.evaluation import Judging
from grasprefine.geometry import metres_to_pixels
from grasprefine.pipeline import RefineMode, open_run
from grasprefine.report.figures import overlay, png_bytes, reward_curves, trials_histogram
from grasprefine.report.summary import RunSummary, Table, runs_table
from grasprefine.sim.camera import camera_model
from grasprefine.types import GraspRect
from grasprefine.versions import versions_text

_STYLE = (
    "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}"
    "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px;text-align:left}"
    "th{background:#f3f3f3}figure{display:inline-block;margin:6px;text-align:center;font-size:12px}"
    "img{max-width:100%}h1{font-size:1.6em}.lead{font-size:1.05em;background:#f6f8fa;padding:.6em .8em}"
)


@dataclass(frozen=True)
class _Section:
    """One section of the report: a title, a paragraph, a table and figures (caption, PNG), any of them empty."""

    title: str
    text: str = ""
    table: Table = field(default_factory=lambda: Table([], []))
    figures: tuple[tuple[str, bytes], ...] = ()


def write_report(run_dir: Path, compare: Sequence[Path] = ()) -> tuple[Path, Path]:
    """Write the report of the run in ``run_dir``, with a section comparing it to the runs in ``compare`` (if
    any); returns the paths of ``report.md`` and ``report.html``.

    Its first screen answers, in this order: which world and objective, what the objects were (counted once),
    what each refiner rescued with its interval, how robust and transferable the refined grasps are; the
    details (equal-budget comparison, per-object robustness, transfer, time, errors, grasps) follow."""
    with open_run(run_dir) as run:
        summary = RunSummary.load(run)
    others = [(str(folder), RunSummary.read(folder)) for folder in compare]
    title = f"grasprefine report: world `{summary.config.sim.world}`, objective `{summary.objective}`"
    sections = _sections(summary)
    if others:
        text = (
            "This run and the runs named beside it, per refiner: robust success and transfer as in the sections "
            "above, each with its denominator ('not checked': run `grasprefine robustness` or `grasprefine "
            "transfer` on that run)."
        )
        sections.append(_Section("Runs compared", text, runs_table([(str(run_dir), summary), *others])))
    sections.append(_grasps_section(summary))
    files = run_dir / "report_files"
    files.mkdir(exist_ok=True)
    names: dict[int, str] = {}
    for index, (_, png) in enumerate(f for section in sections for f in section.figures):
        name = f"figure_{index:03d}.png"
        (files / name).write_bytes(png)
        names[index] = name
    md_path, html_path = run_dir / "report.md", run_dir / "report.html"
    lead = summary.headline()
    md_path.write_text(_markdown(title, lead, sections, list(names.values())))
    html_path.write_text(_html(title, lead, sections))
    return md_path, html_path


def _sections(summary: RunSummary) -> list[_Section]:
    config = summary.config
    refined = "the objects ungraspable by geometry (the paper's experiment)"
    if config.refine != RefineMode.UNGRASPABLE:
        refined = "every object with a failed candidate"
    judge = config.make_objective()
    objects = (
        f"Each object's geometric candidates were judged by the objective ({judge.meaning}); an object is "
        "graspable by geometry when one of them succeeded."
    )
    if summary.unjudged_candidates and config.judging is Judging.UNTIL_SUCCESS_AND_FAILURE:
        objects += (
            " Each object's candidates were judged in a seeded random order until one had succeeded and one failed "
            "(the same classes as judging them all; the first failure is the refined start, a uniform draw among "
            f"the failed candidates): {summary.unjudged_candidates:,} candidates were not needed and were left "
            "without an estimate."
        )
    elif summary.unjudged_candidates:
        objects += (
            " Each object's candidates were judged in the order of their N-trial results until one succeeded (the "
            f"same classes as judging them all): {summary.unjudged_candidates:,} candidates after a success were "
            "left without an estimate."
        )
    unit = judge.budget_unit
    rescued = (
        f"Refined: {refined}, from one failed candidate each, with a budget of {config.budget} simulated "
        f"{unit} (cache hits free); every refined grasp is verified afresh, on {unit} no search used. "
        + summary.denominator_note()
        + " Robust success and transfer are filled by `grasprefine robustness RUN_DIR` and `grasprefine transfer "
        "RUN_DIR` (sections below)."
    )
    comparison = (
        f"Simulated {unit} to the first success: those the search spent until it first found "
        f"{judge.first_success}, over the refinements whose best grasp was then verified; the others are counted "
        "as censored (no verified first success within the budget: unverified, or verified on fresh samples "
        "although its search met no success, which a grasp near the target can be). Simulated "
        f"{unit} used: all the search spent; the stop rule ends a search at {judge.stop_rule}."
    )
    settings = (
        f"Seed {config.seed} (object sample seed {config.sample_seed}), refiners "
        f"{', '.join(summary.refiners) or '–'}. Library versions when the run started: "
        + (versions_text(summary.versions) if summary.versions else "not recorded (the run is older than that record)")
        + "."
    )
    curves = [
        (caption, png_bytes(figure))
        for caption, figure in (
            (
                f"Simulated {unit} to the first success of each verified refinement, per refiner",
                trials_histogram(
                    summary.refinements,
                    summary.refiners,
                    judge.first_success,
                    {refiner: len(summary.errors_of(refiner)) for refiner in summary.refiners},
                    unit,
                ),
            ),
            (
                "Average reward per episode (the paper's learning curves)",
                reward_curves(summary.refinements, summary.refiners),
            ),
        )
        if figure is not None
    ]
    errors = summary.error_table()
    return [
        _Section("Objects", objects, summary.objects_table()),
        _Section("What the refiners rescued", rescued, summary.rescue_table(), tuple(curves)),
        _Section("Refiners at equal budget", comparison, summary.comparison_table()),
        *_fidelity_sections(summary),
        _Section("Time per stage", "", summary.stage_table()),
        _Section("Errors", "" if errors.rows else "No object or refinement failed.", errors),
        _Section("Settings", settings),
    ]


def _grasps_section(summary: RunSummary) -> _Section:
    """Every refinement's start and best grasp on its object's overhead image, with a legend and a scale bar."""
    images = {o.name: o.image_png for o in summary.objects if o.image_png}
    camera = camera_model(summary.config.sim.camera)
    height = summary.config.sim.camera.height_m  # the table plane's distance from the camera
    unit = summary.config.make_objective().budget_unit
    jaw_px = metres_to_pixels(camera, summary.config.sim.gripper.pad_size[1], height)
    centimetre_px = metres_to_pixels(camera, 0.01, height)
    framed: dict[str, list[GraspRect]] = {}  # every grasp shown of an object: its views show the same part
    for row in summary.refinements:
        framed.setdefault(row.object, []).extend([row.start, row.best])
    figures = []
    for row in summary.refinements:
        if row.object in images:
            verdict = "verified" if row.verified_success else "not verified"
            caption = f"{row.object} · {row.refiner} · {verdict} · {row.trials_used} {unit} used"
            picture = overlay(
                images[row.object], row.start, row.best, row.verified_success, jaw_px, centimetre_px, framed[row.object]
            )
            figures.append((caption, picture))
    text = (
        "Red: the failed candidate a refiner started from; green: its best grasp, verified; orange: its best "
        "grasp, not verified. Thick sides are the jaws; the bar is 1 cm at the table plane. The views of one "
        "object show the same part of its image at the same scale."
    )
    return _Section("Start and best grasps", text if figures else "", figures=tuple(figures))


def _fidelity_sections(summary: RunSummary) -> list[_Section]:
    """Robustness (per object, per refiner) and transfer; a section not yet checked names its command."""
    objective = summary.objective
    searched = f"Objective `{objective}`: the refiners searched for {summary.config.make_objective().meaning}."
    refined = len(summary.refined_objects)
    if not summary.robustness:
        missing = (
            f"Not checked ({refined} refined objects): `grasprefine robustness RUN_DIR` fills this section. {searched}"
        )
        robustness = [_Section("Robust success", missing)]
    else:
        samples = sorted({r.samples for r in summary.robustness})
        seeds = sorted({r.seed for r in summary.robustness})
        text = (
            f"{searched} Every refined object's start (the failed candidate the refiners started from), best "
            "geometric candidate (most successful, then highest scoring, over the run's N trials) and refined "
            f"grasps are executed under the same {'/'.join(map(str, samples))} samples of the uncertainty model "
            f"(seed {'/'.join(map(str, seeds))}; object moved ±5 mm and ±5°, friction 0.5–1.5×, mass 0.5–2×, "
            "execution off by ±2 mm and ±2°). Each cell: successes / perturbed executions = robust success p "
            "[95 % Wilson interval]. 'not checked': the grasp has no robustness result (run `grasprefine "
            "robustness RUN_DIR` again); 'refiner raised': the refiner errored on the object, so no grasp exists."
        )
        paired = (
            "Per refiner, over the objects with both a refined and a geometric result: medians of p and how many "
            "objects' refined grasp is more, equally or less robust than their best geometric candidate; objects "
            "without a result are counted in the columns beside."
        )
        robustness = [
            _Section("Robust success per refiner", paired, summary.robustness_summary_table()),
            _Section("Robust success per object", text, summary.robustness_table()),
        ]
    if not summary.transfer:
        text = f"Not checked ({refined} refined objects): `grasprefine transfer RUN_DIR [--to pybullet|ur5]` fills it."
        transfer = _Section("Transfer to other models", text)
    else:
        text = (
            f"{searched} Each grasp is re-run with the run's {summary.config.trials} seeded trials in the other model "
            "and holds when all of them succeed. Transfer rate: refined grasps verified in MuJoCo that hold / "
            "refined grasps verified in MuJoCo [95 % Wilson interval]; unverified refined grasps are outside the "
            "rate and counted beside it."
        )
        transfer = _Section("Transfer to other models", text, summary.transfer_table())
    return [*robustness, transfer]


def _markdown(title: str, lead: str, sections: list[_Section], names: list[str]) -> str:
    lines = [f"# {title}", "", lead, ""]
    figure_names = iter(names)
    for section in sections:
        if not (section.text or section.table.rows or section.figures):
            continue
        lines += [f"## {section.title}", ""]
        if section.text:
            lines += [section.text, ""]
        if section.table.rows:
            lines += [section.table.markdown(), ""]
        for caption, _ in section.figures:
            lines += [f"![{caption}](report_files/{next(figure_names)})", "", f"*{caption}*", ""]
    return "\n".join(lines) + "\n"


def _html(title: str, lead: str, sections: list[_Section]) -> str:
    tab = escape(title.replace("`", ""))  # a browser's tab shows no markdown
    parts = [
        f"<!doctype html><html><head><meta charset='utf-8'><title>{tab}</title><style>{_STYLE}"
        f"</style></head><body><h1>{_code(title)}</h1><p class='lead'>{_code(lead)}</p>"
    ]
    for section in sections:
        if not (section.text or section.table.rows or section.figures):
            continue
        parts.append(f"<h2>{escape(section.title)}</h2>")
        if section.text:
            parts.append(f"<p>{_code(section.text)}</p>")
        if section.table.rows:
            parts.append(section.table.html())
        for caption, png in section.figures:
            data = base64.b64encode(png).decode()
            parts.append(
                f"<figure><img src='data:image/png;base64,{data}' alt='{escape(caption)}'>"
                f"<figcaption>{escape(caption)}</figcaption></figure>"
            )
    parts.append("</body></html>")
    return "".join(parts)


def _code(text: str) -> str:
    """Escaped text with Markdown's `code` spans as <code> elements."""
    pieces = escape(text).split("`")
    return "".join(f"<code>{piece}</code>" if index % 2 else piece for index, piece in enumerate(pieces))
