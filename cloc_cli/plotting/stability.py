"""Plots of stability results (take result objects, return figures, never save)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ..errors import ParameterError
from ..stability.coordinates import spr_curve, spr_grid
from ..stability.report import StabilityReport


def _hbeta_parameters(report: StabilityReport):
    """(beta, P_rho, source) to plot: frequency-check optimum, else the LMI's last solution."""
    if report.frequency is not None and report.frequency.beta is not None:
        return report.frequency.beta, report.frequency.P_rho, "frequency-check optimum"
    if report.hbeta is not None and report.hbeta.beta is not None:
        return report.hbeta.beta, report.hbeta.P_rho, (
            f"LMI solution at sigma = {report.hbeta.sigma_certificate:.4g} rad/s")
    return None


def _hbeta_panel(ax, report: StabilityReport, params) -> None:
    """``|lambda_min He H_beta(j w)|`` on log axes, green where positive (SPR holds there), red
    where not: one log axis instead of a symlog one, whose labels collide around 0."""
    beta, P_rho, source = params
    omega = spr_grid(report.loop, 3000)
    omega = omega[omega > 0]
    lam = spr_curve(report.loop, beta, P_rho, omega) / np.linalg.norm(P_rho, 2)
    f = omega / (2 * np.pi)
    name = "Re H_beta(jw)" if report.n_reset == 1 else "lambda_min He H_beta(jw)"
    mag = np.abs(lam)
    for mask, color, label in ((lam > 0, "tab:green", f"{name} > 0 (SPR there)"),
                               (lam <= 0, "tab:red", f"{name} <= 0")):
        if np.any(mask & (mag > 0)):   # a legend entry only for a curve that is drawn
            ax.loglog(f, np.where(mask & (mag > 0), mag, np.nan), color=color, label=label)
    title = f"{report.name}: H_beta for {source}"
    if not report.base_linear_stable:
        title += "\n(base linear loop unstable: H_beta cannot be SPR)"
    ax.set_title(title, fontsize=10)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(f"|{name}| / ||P_rho|| [s]")
    ax.grid(True, which="major", alpha=0.3)
    ax.legend(loc="best", fontsize=8)


def _sampled_panel(ax, report: StabilityReport) -> None:
    """What the sampled verdict is about: ``V`` at the checkpoints of the sampled runs against
    the certified bound (certified), else ``rho(J Phi^j)`` over the tail with the reset
    intervals seen (why a reset-interval condition cannot hold)."""
    s = report.sampled
    c = s.certificate
    head = (f"sampled loop at {s.sample_rate_hz:.6g} Hz ({s.loop.discretisation}, delay "
            f"{s.loop.delay:g}): {s.verdict}")
    if c is not None and c.trajectories is not None and c.trajectories.curves:
        dt = s.loop.sample_time
        for k, (samples, logv) in enumerate(c.trajectories.curves):
            ax.plot(samples * dt * 1e3, logv, color="tab:purple", lw=0.8, alpha=0.6,
                    label="V at the checkpoints of sampled runs" if k == 0 else None)
            ax.plot(samples * dt * 1e3, np.arange(samples.size) * np.log10(c.lambda_factor),
                    color="k", lw=0.8, ls="--",
                    label=f"certified bound lambda^k, lambda = {c.lambda_factor:.6g}"
                    if k == 0 else None)
        ax.set_xlabel("time [ms]")
        ax.set_ylabel("log10 V / V(first checkpoint)")
        head += (f"\nN = {c.N}, verified margin {c.margin:.3g}, V checked along "
                 f"{c.trajectories.n_runs} runs")
    elif c is not None:
        j = np.arange(1, c.spectral_radius.size + 1)
        ax.semilogy(j, c.spectral_radius, color="tab:purple", label="rho(J Phi^j)")
        ax.axhline(1.0, color="k", lw=0.8, ls="--")
        lo, hi = c.simulated_intervals
        ax.axvspan(lo, hi, color="tab:gray", alpha=0.2,
                   label=f"reset intervals seen: {lo}-{hi} samples")
        ax.set_xlabel("reset interval j [samples]")
        ax.set_ylabel("spectral radius of the reset-to-reset map")
        head += f"\nnot certified: {c.note}"[:160]
    else:
        ax.text(0.5, 0.5, f"linear sampled loop: rho(Phi) = {s.base_spectral_radius:.6g}",
                ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
    ax.set_title(head, fontsize=9)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)


def plot_stability(report: StabilityReport, axes=None):
    """``|Re H_beta(j w)|`` (``lambda_min`` of its Hermitian part for ``n_r > 1``), coloured by
    sign, for the best ``beta`` (reset loops), and ``||x(t)|| / ||x(t_0)||`` of every
    simulation. A linear loop has no H_beta panel (its eigenvalues decide).

    Parameters
    ----------
    report : StabilityReport
    axes : sequence of matplotlib Axes, optional
        Two for a reset loop (H_beta, simulations), one for a linear loop, and one more when
        the report has a sampled analysis (what the sampled verdict is about: ``V`` along the
        sampled runs against the certified bound, or ``rho(J Phi^j)`` when not certified).

    Returns
    -------
    matplotlib.figure.Figure
    """
    params = _hbeta_parameters(report) if report.n_reset > 0 else None
    n_panels = (2 if params is not None else 1) + (report.sampled is not None)
    if axes is None:
        fig, axes = plt.subplots(n_panels, 1, figsize=(8, 3.2 + 3.4 * (n_panels - 1)),
                                 squeeze=False)
        axes = list(axes[:, 0])
    else:
        axes = list(np.atleast_1d(axes))
        if len(axes) != n_panels:
            raise ParameterError("axes", f"expected {n_panels} axes for this loop; found "
                                 f"{len(axes)}")
        fig = axes[0].figure
    if params is not None:
        _hbeta_panel(axes[0], report, params)
    if report.sampled is not None:
        _sampled_panel(axes[-1], report)
    ax_s = axes[1 if params is not None else 0]
    sim = report.simulation
    ratio = sim.lognorm - sim.log_start[:, None]
    labelled = set()
    for r in range(ratio.shape[0]):
        initial = sim.kind[r] == "initial"
        kind = "random initial states" if initial else "disturbance pulses"
        ax_s.plot(sim.t * 1e3, ratio[r] / np.log(10), color="tab:blue" if initial else
                  "tab:orange", lw=0.5, alpha=0.5, label=None if kind in labelled else kind)
        labelled.add(kind)
    t_fit = np.array(sim.t_fit)
    ax_s.plot(t_fit * 1e3, -sim.worst_decay_rate * (t_fit - t_fit[0]) / np.log(10)
              + np.max(ratio[:, np.searchsorted(sim.t, t_fit[0])]) / np.log(10), "k--",
              label=f"worst decay rate {sim.worst_decay_rate:.4g} 1/s")
    ax_s.set_xlabel("time [ms]")
    ax_s.set_ylabel("log10 ||x(t)|| / ||x(t0)||")
    title = (f"continuous-time loop, {ratio.shape[0]} simulations: "
             f"{report.continuous_verdict or report.verdict}")
    if params is None:
        title = f"{report.name}: {title}"
    if report.sampled is not None:
        title += f"\noverall verdict: {report.verdict}"
    ax_s.set_title(title, fontsize=10)
    leg = ax_s.legend(loc="best", fontsize=8)
    for line in leg.get_lines():   # the thin, faint run lines make faint legend keys
        line.set_linewidth(1.5)
        line.set_alpha(1.0)
    ax_s.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig
