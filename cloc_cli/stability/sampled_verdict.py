"""The sampled verdict of one loop: linear loops by ``rho(Phi)``, reset loops by the sampled
certificate (never "certified" when a sampled simulation diverges)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .regional import RegionalCertificate, RegionCheck, linear_region, verify_region
from .sampled import VERDICT_SAMPLED, SampledCertificate, sampled_certificate
from .sampled_loop import SampledLoop

# ----------------------------------------------------------------------------------------------
# the sampled part of a stability report
# ----------------------------------------------------------------------------------------------

VERDICT_SAMPLED_LINEAR = "certified stable (sampled, linear)"
VERDICT_SAMPLED_UNSTABLE = "unstable (sampled)"
VERDICT_SAMPLED_DECAY = "not certified (sampled); all simulations decay"
VERDICT_SAMPLED_INCONCLUSIVE = "not certified (sampled); simulations inconclusive"


@dataclass(frozen=True)
class SampledAnalysis:
    """Stability of the sampled loop: linear loops by the spectral radius of ``Phi``, reset loops
    by :func:`sampled_certificate`.

    Attributes
    ----------
    loop : SampledLoop
    base_spectral_radius : float
        ``rho(Phi)`` (< 1: the sampled base linear loop is stable).
    certificate : SampledCertificate or None
        None for a controller without reset states.
    verdict : str
    where : str
        Words on the plant and limits of the sampled loop (set by the caller), e.g. "on the
        surrogate; +-10 V saturation not modelled".
    region : RegionalCertificate or None
        With the loop's command limits and a certificate: the sublevel set of ``V_T`` on which
        the limit never acts (:func:`cloc_cli.stability.regional.linear_region`).
    region_check : RegionCheck or None
        Its independent check (:func:`cloc_cli.stability.regional.verify_region`).
    """

    loop: SampledLoop = field(repr=False)
    base_spectral_radius: float
    certificate: SampledCertificate | None
    verdict: str
    where: str = ""
    region: RegionalCertificate | None = None
    region_check: RegionCheck | None = None

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.loop.sample_time

    def describe(self, timing: bool = True) -> str:
        """One sentence for the report (``timing``: :meth:`SampledCertificate.describe`)."""
        head = (f"sampled at {self.sample_rate_hz:.6g} Hz ({self.loop.discretisation}, delay "
                f"{self.loop.delay:g}{', ' + self.where if self.where else ''}): ")
        if self.certificate is None:
            return head + (f"linear loop, rho(Phi) = {self.base_spectral_radius:.6g}")
        c = self.certificate
        rho = c.spectral_radius
        above = np.flatnonzero(rho > 1) + 1
        tail = ("; rho(J Phi^j) <= 1 for all j <= N" if above.size == 0 else
                f"; rho(J Phi^j) > 1 for j = {above.min()}..{above.max()} (max {rho.max():.3g}),"
                f" so no reset-interval condition without sign conditions can hold there")
        return head + c.describe(timing) + tail + self._describe_region()

    def _describe_region(self) -> str:
        r, chk = self.region, self.region_check
        if r is None or chk is None:
            return ""
        u, y = self.loop.command_unit, self.loop.output_unit
        if not chk.passed:
            return (f"; region with the command limit not verified (level ratio "
                    f"{chk.level_ratio:.6g}, clipped {chk.clipped:.3g} {u})")
        return (f"; with the command limit +-{r.u_limit:g} {u}: every state with V_T <= "
                f"{r.level:.6g} converges without reaching the limit (|e| <= "
                f"{r.error_extent / self.loop.output_scale:.4g} {y}, |u| <= "
                f"{r.command_extent:.4g} {u} at the checkpoint; set by {r.worst}; verified "
                f"along {chk.n_runs} saturated runs from its boundary)")


def analyse_sampled(loop: SampledLoop, seed: int = 0, n_runs: int = 48,
                    where: str = "", time_limit_s: float | None = None,
                    progress=None, n_check_runs: int | None = None,
                    n_samples: int | None = None) -> SampledAnalysis:
    """The sampled verdict (never "certified" for a loop that diverges in simulation).

    The rule, the same as for the continuous-time simulations (:data:`VERDICT_RULE`): a run
    *decays* when its rate is positive and it drops by more than 1e3 over the run, it
    *diverges* when its rate is negative and it grows by more than 1e3; "all simulations decay"
    needs every run to decay, "unstable" one run to diverge; otherwise "inconclusive".
    ``time_limit_s``, ``progress``, ``n_check_runs`` and ``n_samples`` (run length):
    :func:`sampled_certificate`."""
    rho = float(np.max(np.abs(np.linalg.eigvals(loop.Phi)))) if loop.n else 0.0
    if not loop.has_reset:
        verdict = VERDICT_SAMPLED_LINEAR if rho < 1 else VERDICT_SAMPLED_UNSTABLE
        return SampledAnalysis(loop, rho, None, verdict, where)
    cert = sampled_certificate(loop, seed=seed, n_runs=n_runs, time_limit_s=time_limit_s,
                               progress=progress, n_check_runs=n_check_runs,
                               n_samples=n_samples)
    region = region_check = None
    # the region is built on the checkpoints of the form of sampled.py's module docstring, so
    # not for a certificate of the macro form
    if cert.certified and not cert.macro and loop.u_limits is not None and loop.k_u is not None:
        zl = loop.transformed(cert.T)
        region = linear_region(zl, cert.P, cert.N, loop.u_limits, cert.lambda_factor, T=cert.T)
        region_check = verify_region(zl, cert.P, cert.N, region, loop.u_limits,
                                     classes=cert.classes, seed=seed)
    if cert.certified:
        verdict = VERDICT_SAMPLED
    elif cert.diverged:
        verdict = VERDICT_SAMPLED_UNSTABLE
    elif cert.all_decay:
        verdict = VERDICT_SAMPLED_DECAY
    else:
        verdict = VERDICT_SAMPLED_INCONCLUSIVE
    return SampledAnalysis(loop, rho, cert, verdict, where, region, region_check)
