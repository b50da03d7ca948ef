"""Closed-loop simulation at the sampling rate (Sections IV-V of the paper) and Table II.

The loop
--------
A compiled controller (:class:`~cloc_cli.model.system.ResetSystem`) runs in discrete time at the
sample time ``T`` of the experiment spec (10 kHz by default):

* **Controller discretisation: Tustin by default, ZOH as the alternative**
  (:func:`discretise_loop`, ``controller_discretisation`` in the experiment spec). Tustin's
  command reacts to ``e[k]`` in the same sample; its states are not the continuous ones, so the
  reset acts on the continuous-equivalent state. ZOH (exact for a held error) keeps the
  continuous states (diagonal ``A_R``) but a strictly proper controller's ``u[k]`` cannot see
  ``e[k]``: about one sample of loop delay (5.4 deg at 150 Hz), which the CLOC-PI loops do not
  survive at 10 kHz (docs/simulate.md).
* **Reset** (``A_R`` in the discrete coordinates) at sample ``k`` when the sampled error is
  exactly zero or has the opposite sign of the previous sample's error, before the output is
  computed; never for a controller without reset states.
* **Plant**: exact ZOH discretisation of the (strictly proper) plant model; the command is held
  over ``[kT, (k+1)T)``, or over the next interval with a one-sample computation delay.
* **Sensor**: encoder quantisation ``q round(y/q)`` (100 nm), then additive white noise (uniform in
  ``[-a, a]``, seeded) that only the controller sees. Reported errors are ``r - q round(y/q)``:
  the true position as the encoder reads it, without the injected noise.
* **Feedforward** ``u_ff = F(s) r`` with ``F = G^-1 / prod(1 + s/w_m)`` (the plant model inverted
  and made strictly proper, poles ``w_m`` in the spec), or the exact inverse from the analytic
  trajectory derivatives, or none.
* **Divergence**: a run stops when ``|r - y_q|``, the feedback command or the norm of the state
  exceeds the spec's bounds (or turns NaN); it is reported with the time, and never written.

The hot loop is :func:`cloc_cli.simulation.kernel.run_loop`; :func:`simulate` runs it specialised
for the loop's orders and delay (:func:`cloc_cli.simulation.kernel.select_kernel`, equal to it bit
for bit); :func:`reference_step` is the same step in plain numpy (:func:`simulate_reference`
loops it; tests compare the two).
"""
