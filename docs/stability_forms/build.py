"""Build the testbed (and exact) sampled loops of CLOC-PI 1/2 exactly as check_stability does,
in the certificate's coordinates, and save Phi, J, c, T to
results/stability_forms/loops/<name>.npz."""
import sys
from pathlib import Path

import numpy as np

from cloc_cli.api.stability import _load, _sampled_plant, _sampled_setup
from cloc_cli.stability.sampled import certificate_scaling, sampled_loop

exp = sys.argv[1] if len(sys.argv) > 1 else "configs/experiments/spyder.yaml"
tag = "testbed" if "exact" not in exp else "exact"
specs = [f"configs/controllers/{s}.yaml" for s in
         ("cloc_pi_1", "cloc_pi_2", "cglp_pid", "cglp_pi")]
T_s, delay, method, truth, model, sat = _sampled_setup(exp, None, None)
out = Path("results/stability_forms/loops")
out.mkdir(parents=True, exist_ok=True)
for name, c, p in _load(specs, None):
    compiled, _ = c.compile_with_kp(p)
    sim_plant, where = _sampled_plant(p, truth, model, sat)
    sl = sampled_loop(sim_plant, compiled, T_s, delay=delay, discretisation=method,
                      u_limits=sat)
    T = certificate_scaling(sl.Phi, sl.J)
    zl = sl.transformed(T)
    np.savez(out / f"{name}_{tag}.npz", Phi=zl.Phi, J=zl.J, c=zl.c, T=T, b_d=zl.b_d,
             sample_time=sl.sample_time, Phi0=sl.Phi, J0=sl.J, c0=sl.c, b_d0=sl.b_d)
    print(name, tag, zl.n, np.max(abs(np.linalg.eigvals(zl.Phi))), np.linalg.cond(zl.J))
