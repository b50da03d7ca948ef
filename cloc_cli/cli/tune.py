"""``cloc tune``: CLOC ``A_rho`` sweep + refinement, a realisability-constrained CLOC design, or a
CgLp design, from a tuning spec (the work is :func:`cloc_cli.api.tune.tune`)."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import DEFAULT_OUT, handle_errors, print_table, progress_bar, warn


def tune(
    spec: Path = typer.Argument(..., help="Tuning spec (YAML, kind: cloc or cglp)."),
    step: float | None = typer.Option(None, "--step", help="Grid step delta of each gamma_i in "
                                      "-1:delta:1, in (0, 2] (default: the spec's, else 0.05)."),
    workers: int | None = typer.Option(None, "--workers", help="Local worker processes "
                                       "(default: all cores)."),
    scheduler: str | None = typer.Option(None, "--scheduler", help="dask.distributed scheduler "
                                         "address; runs the chunks there instead."),
    top: int | None = typer.Option(None, "--top", help="Best points kept, refined and written "
                                   "(default: the spec's, else 5)."),
    points: int | None = typer.Option(None, "--points", help="Band frequencies M of the slope "
                                      "objective (default: the spec's, else 21)."),
    experiment: Path | None = typer.Option(None, "--experiment", help="Experiment spec of the "
                                           "stage checks and the design (default: the spec's "
                                           "experiment:, else configs/experiments/spyder.yaml)."),
    scheduler_timeout: float = typer.Option(10.0, "--scheduler-timeout", help="Seconds every "
                                            "wait on the scheduler may take: connecting, and "
                                            "its cluster having no worker."),
    yes: bool = typer.Option(False, "--yes", help="Start a very large run without asking."),
    out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder (writes DIR/tune/NAME/)."),
) -> None:
    """Tune a CLOC filter's A_rho to a complex-order target (or design a CgLp).

    \b
    Writes DIR/tune/NAME/ (NAME: the spec's name, file-safe):
      best.csv, summary.csv, landscape.npz, tuned.yaml, df_vs_target.png, landscape.png,
      family.csv (when the spec traces a family)
      (kind: cglp: cglp.csv, tuned.yaml, cglp_df.png)
      (a spec with design: front.csv, front.png, summary.csv, tuned.yaml)
    While it runs, finished chunks are checkpointed in DIR/tune/NAME/checkpoint/ (removed
    after a successful run; an interrupted run resumes from them).
    """
    from ..api.tune import CglpReport, DesignReport
    from ..api.tune import tune as run_tune
    from ..io.artifacts import check_output_dir
    from ..io.specs import load_tuning_spec

    check_output_dir(out, "tune")
    problem = load_tuning_spec(spec)
    folder = Path(out) / "tune" / problem.name
    check_output_dir(folder)
    bar = {}  # opened at the first finished chunk: errors before any work are one line

    def progress(done: int, total: int) -> None:
        if not bar:
            bar["bar"] = progress_bar()
            bar["bar"].start()
            bar["task"] = bar["bar"].add_task("chunks", total=None)
        bar["bar"].update(bar["task"], completed=done, total=total)

    def log(message: str) -> None:
        if bar:
            bar["bar"].console.print(message, markup=False, highlight=False)
        else:
            typer.echo(message, err=True)

    try:
        report = run_tune(spec, step=step, points=points, top=top, workers=workers,
                          scheduler=scheduler, scheduler_timeout_s=scheduler_timeout, yes=yes,
                          experiment=experiment, checkpoint_dir=folder / "checkpoint",
                          progress=progress, log=log)
    finally:
        if bar:
            bar["bar"].stop()
    paths = report.save(out)
    if isinstance(report, CglpReport):
        _print_cglp(report)
    elif isinstance(report, DesignReport):
        _print_design(report)
    else:
        _print_cloc(report)
    for w in report.warnings:
        warn(w)
    typer.echo(f"wrote {len(paths)} files to {Path(out) / 'tune' / report.name}")


def _print_cloc(report) -> None:
    from ..io.formats import tune as fmt

    result = report.result
    problem = result.problem
    n, loop = problem.n, problem.loop is not None
    g_t, p_t = problem.target_slopes
    cols = ["local_gain_slope_db_per_dec", "local_phase_slope_deg_per_dec",
            "window_gain_slope_db_per_dec", "window_phase_slope_deg_per_dec",
            "band_gain_slope_db_per_dec", "band_phase_slope_deg_per_dec"]
    cols += ["phase_margin_deg", "third_harmonic_db"] if loop else ["filter_third_harmonic_db"]
    rows = [[r["source"], *[r[f"gamma_{i + 1}"] for i in range(n)], r["objective"],
             *[r[c] for c in cols]] for r in fmt.best_rows(result)]
    objective = problem.slope_objective(result.model.points).describe()
    print_table(f"cloc tune {problem.name}: target {g_t:.4g} dB/dec, {p_t:.4g} deg/dec; "
                f"objective: {objective}",
                ["source", *[f"gamma_{i + 1}" for i in range(n)], "objective",
                 "local dB/dec", "local deg/dec", "window dB/dec", "window deg/dec",
                 "band dB/dec", "band deg/dec",
                 *(["PM deg", "L3/L1 dB"] if loop else ["G3/G1 dB"])], rows)
    typer.echo(f"tuned: {result.tuned.source} point, {result.choice}")
    for label, s in result.loops.items():
        pm = "-" if s.phase_margin_deg is None else f"{s.phase_margin_deg:.4g} deg"
        h3 = "-" if s.third_harmonic_ratio_db is None else f"{s.third_harmonic_ratio_db:.4g} dB"
        xo = "none" if s.crossover_hz is None else f"{s.crossover_hz:.6g} Hz"
        gm = "-" if s.gain_margin_db is None else \
            f"{s.gain_margin_db:.4g} dB at {s.gain_margin_freq_hz:.5g} Hz"
        typer.echo(f"{label} loop: K_p {s.kp:.6g}, crossover {xo}, PM {pm}, GM {gm}, "
                   f"|L3/L1| {h3}")
    if report.stage is not None:
        typer.echo(report.stage.describe())
    typer.echo(f"refinement improved the best grid objective by {100 * result.improvement:.3g} % "
               f"({result.best_grid.objective:.6g} -> {result.best_refined.objective:.6g})")


def _print_cglp(report) -> None:
    from ..io.formats import tune as fmt

    d = report.design
    rows = fmt.cglp_rows(d)
    print_table(f"cloc tune {report.name}: CgLp design ({d.mode}; {len(rows)} candidates, the "
                "chosen first)", list(fmt.CGLP_COLUMNS), [[r[c] for c in fmt.CGLP_COLUMNS]
                                                          for r in rows[:10]])


def _print_design(report) -> None:
    from ..io.formats import tune as fmt

    d = report.design
    rows = fmt.front_rows(d)
    shown = ["structure", "a_rho", "phase_slope_deg_per_dec", "phase_margin_deg",
             "peak_command", "realisable"]
    print_table(f"cloc tune {report.name}: design front ({len(rows)} candidates)",
                shown, [[r[c] for c in shown] for r in rows if r["on_front"]][:15])
    typer.echo(d.describe())


def register(app: typer.Typer) -> None:
    app.command("tune")(handle_errors(tune))
