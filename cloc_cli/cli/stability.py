"""``cloc stability``: H_beta, frequency-domain, reset-interval and simulation evidence, with a
plain-words verdict per loop; ``--sampled`` adds the certificate of the sampled loop."""

from __future__ import annotations

from pathlib import Path

import typer

from ._common import DEFAULT_OUT, handle_errors, print_table, progress_bar
from ._kp import RESOLVE_KP_OPTION, echo_kp

#: what "not certified; all simulations decay" means, printed under the table
EXPLAIN_DECAY = (
    "'not certified; all simulations decay': no sufficient condition cloc tried holds, but every "
    "simulation (random initial states and disturbance pulses, exact flow) decays. H_beta needs "
    "a Hurwitz base linear loop; the reset-interval condition must hold for every sequence of "
    "intervals in the observed range. Evidence, not proof; try --sampled (the certificate of "
    "the loop cloc simulate runs) and docs/stability.md.")


def register(app: typer.Typer) -> None:
    @app.command("stability")
    @handle_errors
    def stability(
        specs: list[Path] = typer.Argument(None, help="Controller specs (default: the five "
                                           "paper controllers)."),
        plant: Path = typer.Option(None, "--plant", help="Plant spec (overrides the specs' "
                                   "own plant)."),
        resolve_kp: bool = RESOLVE_KP_OPTION,
        seed: int = typer.Option(0, "--seed", help="Seed of the random initial states and "
                                 "disturbance pulses."),
        samples: int = typer.Option(128, "--samples", help="Simulations per loop (half random "
                                    "initial states, half disturbance pulses)."),
        sampled: bool = typer.Option(False, "--sampled", help="Also certify the sampled loop "
                                     "(the one cloc simulate runs): reset-map LMI."),
        experiment: Path = typer.Option(None, "--experiment", help="Experiment spec for "
                                        "--sampled (sample rate, discretisation, delay, truth "
                                        "plant); default configs/experiments/spyder.yaml (the "
                                        "testbed). Implies --sampled."),
        sample_rate: float = typer.Option(None, "--sample-rate", help="Sample rate (Hz) of the "
                                          "sampled loop; default: the experiment's. Implies "
                                          "--sampled."),
        discretisation: str = typer.Option(None, "--discretisation", help="tustin or zoh; "
                                           "default: the experiment's. Implies --sampled."),
        horizon: float = typer.Option(None, "--horizon", help="Length (s) of the "
                                      "continuous-time simulations; default 25 slowest time "
                                      "constants."),
        sampled_runs: int = typer.Option(48, "--sampled-runs", help="Simulations of the "
                                         "sampled loop (they set the tail length N)."),
        check_runs: int = typer.Option(None, "--check-runs", help="Runs (another seed) "
                                       "along which a sampled certificate's V is checked; "
                                       "default the --sampled-runs simulations."),
        sampled_horizon: float = typer.Option(None, "--sampled-horizon", help="Length (s) "
                                              "of the sampled simulations; default 40 "
                                              "longest reset intervals."),
        time_limit: float = typer.Option(None, "--time-limit", help="Wall-time budget (s) "
                                         "of all sampled certificates; what does not fit is "
                                         "not attempted and the report says so."),
        out: Path = typer.Option(DEFAULT_OUT, "--out", help="Output folder (writes "
                                 "DIR/stability/)."),
    ) -> None:
        """Stability verdict per loop: eigenvalues, H_beta, reset intervals, simulations.

        H_beta by LMI and in the frequency domain (certificates verified), a reset-interval
        condition and seeded simulations; with --sampled the reset-map LMI of the sampled loop
        (verified with numpy and along simulations).

        \b
        Writes DIR/stability/ (NAME: each spec's name, file-safe):
          summary.csv, timing.csv (wall times), NAME.png (one per loop)
        """
        from ..api.stability import check_stability
        from ..arguments import check_sample_rate, check_time_limit
        from ..io.artifacts import check_output_dir
        from ..io.formats.stability import SHORT_COLUMNS, short_row
        from ..io.specs import check_specs
        from ..stability.report import VERDICT_RULE, VERDICT_SIM

        check_output_dir(out, "stability")
        check_specs(specs or [], plant, resolve_kp)  # a bad spec refused before the progress bar
        # checked here under the options' names (the library names them sample_rate_hz, ...)
        if sample_rate is not None:
            check_sample_rate(sample_rate, "sample_rate", maximum=1e9)
        for value, name in ((time_limit, "time_limit"), (horizon, "horizon"),
                            (sampled_horizon, "sampled_horizon")):
            check_time_limit(value, name)
        with progress_bar() as bar:
            task = bar.add_task("stability", total=None)

            def progress(done: int, total: int, message: str) -> None:
                bar.update(task, completed=done, total=total, description=message[:60])
                if "estimate" in message:     # problem size and estimate, before each solve
                    bar.console.print(message)

            result = check_stability(specs or None, plant=plant, seed=seed, samples=samples,
                                     horizon_s=horizon, sampled=sampled, experiment=experiment,
                                     sample_rate_hz=sample_rate, discretisation=discretisation,
                                     sampled_runs=sampled_runs, sampled_check_runs=check_runs,
                                     sampled_horizon_s=sampled_horizon,
                                     time_limit_s=time_limit, progress=progress,
                                     resolve_kp=resolve_kp)
        paths = result.save(out)
        reports = result.reports
        print_table("stability", SHORT_COLUMNS, [short_row(r) for r in reports])
        echo_kp(result.kp_lines())
        for r in reports:
            if not hasattr(r, "hbeta"):
                typer.echo(f"{r.name}: {r.reason}")
                continue
            typer.echo(f"{r.name}: {r.verdict}")
            if r.n_reset and not (r.hbeta is not None and r.hbeta.feasible):
                typer.echo(f"  reset-interval condition: {r.other_method_result()}")
            if r.continuous_map is not None:
                typer.echo(f"  {r.continuous_map.describe()}")
            if r.sampled is not None:
                typer.echo(f"  {r.sampled.describe()}")
        if any(getattr(r, "verdict", "") == VERDICT_SIM for r in reports):
            typer.echo(EXPLAIN_DECAY)
        typer.echo(f"Rule: {VERDICT_RULE}")
        skipped = {f"{r.name}: {r.reason}" for r in reports if not hasattr(r, "hbeta")}
        for w in result.warnings:
            if w not in skipped:
                typer.echo(f"warning: {w}")
        typer.echo(f"wrote {len(paths)} files to {Path(out) / 'stability'}")
