"""With saturation off and the truth plant equal to the model, results are byte-identical to the
loop before the testbed (commit d4e88e8): the current kernel against a frozen copy of that
kernel on every paper controller and reference, and the CLI files against their recorded
digests."""

from __future__ import annotations

import hashlib
import platform

import numpy as np
import pytest
import scipy

from cloc_cli.io.artifacts import safe_name
from cloc_cli.io.specs import load_controller, load_experiment
from cloc_cli.simulation.discrete import discretise_loop
from cloc_cli.simulation.experiment import build_reference, sensor_noise
from cloc_cli.simulation.loop import simulate
from cloc_cli.simulation.runs import LEGACY_METRIC_COLUMNS, feedforward_signal

from ..conftest import CONFIGS, PAPER_SPECS

EXACT = CONFIGS / "experiments" / "spyder_exact.yaml"


def _legacy(loop, r, u_ff, noise, opts):
    from ._legacy_kernel import run_loop

    K = r.size
    y, ym, e, u = (np.empty(K) for _ in range(4))
    reset = np.zeros(K, dtype=np.uint8)
    k = run_loop(loop.phi_p, loop.gam_p, loop.c_p, loop.phi_c, loop.gam_c, loop.c_c, loop.d_c,
                 loop.has_reset, np.ascontiguousarray(loop.reset_matrix.T), loop.reset_e, r,
                 u_ff, noise, float(opts.quantum), loop.delay, False, 0.0, 0.0,
                 float(opts.max_error), float(opts.max_command), float(opts.max_state),
                 y, ym, e, u, reset)
    n = K if k < 0 else k + 1
    return y[:n], ym[:n], e[:n], u[:n], reset[:n].astype(bool)


@pytest.mark.parametrize("delay", [0, 1])
def test_kernel_reproduces_the_frozen_kernel_bit_for_bit(delay):
    exp = load_experiment(EXACT)
    assert exp.options.saturation is None and exp.truth is None and exp.delay == 0
    refs = {k: build_reference(exp, k) for k in ("1", "3", "step", "steady")}
    for spec in PAPER_SPECS:
        ctrl = load_controller(spec)
        system = ctrl.compile()
        loop = discretise_loop(ctrl.plant, system, exp.sample_time, delay)
        for key, ref in refs.items():
            K = ref.t.size if key != "steady" else 5000
            u_ff = feedforward_signal(ctrl.plant, exp, ref)[:K]
            noise = sensor_noise(exp, K, 0) if ref.sensor_noise else np.zeros(K)
            new = simulate(loop, ref.r[:K], u_ff, noise, exp.options)
            old = _legacy(loop, np.ascontiguousarray(ref.r[:K]), u_ff, noise, exp.options)
            for a, b, name in zip((new.y, new.y_measured, new.e, new.u, new.reset), old,
                                  ("y", "y_measured", "e", "u", "reset"), strict=True):
                assert a.tobytes() == b.tobytes(), (ctrl.name, key, name)
            assert new.u_demand.tobytes() == new.u.tobytes()


# SHA-256 of `cloc table2` / `cloc simulate --reference 3` outputs on the exact-model experiment,
# per library build (floats are written at full precision, so another BLAS/LAPACK build may round
# the last bit differently). The digests of commit d4e88e8 were taken on an earlier build and no
# longer matched this machine's (numpy 2.4.6, scipy 1.17.1); the record below was taken there
# from main at 7a22ea3, whose simulation code is that of ab71725 (/work/baseline_results of issue
# 18, whose exact_model/table2 files these equal), before the api refactor: the refactor and
# every later change of the kernel must reproduce it bit for bit.
RECORDS = [
    ({"numpy": "2.4.6", "scipy": "1.17.1"}, {
        "table2.csv": "079db3303f912f0d784461ce340731fce8ca9584d5f6a97f748c9a1a81ff2591",
        "table2_vs_paper.csv": "399e2eb9a44dad902affa07cb5891233c6cd31ccfe18a4404413939884a8efb5",
        "kendall_tau.csv": "18ff0c85d9396ed14affc4b5d537a612ed0e0b4b8df19ebfe18b2e1372815139",
        "metrics.csv": "a2f6adebb6b37f2d96ccf19346c074e39464e785f7eec2f19376e4d4c664cb57",
    }, {
        "PID.csv": "1e11d7d6fbb4f5b335b8fb69f5f357a0d7be090acc1a2fbebcf00b677309c140",
        "CgLp-PID_GFORE.csv": "ed1d2a9c562c28551539d2a64e874622ceb022af2211b97a0d00c959d7562d85",
        "CgLp-PI_GSORE.csv": "4804d49f28cbdfea4f8b6bb7956c4616d0be9b5b82a96b5694b9ca15f5b71861",
        "CLOC-PI_1.csv": "3581a1e0ce773eb011e50eaa4e1e885e9bd5fc3df6606b20df13aea81e57c746",
        "CLOC-PI_2.csv": "52fe1f399591a463b6e2121be7dc4ef4fabe3798e8297cff7298f206d4e184fa",
        "metrics.csv": "5bce5178fbdf3956eeaac7c04f4add8c65392a991e0ad779523c0100bb862b02",
    }),
]


def _record():
    """The digests recorded with the installed numpy/scipy (x86_64), or None."""
    if platform.machine() != "x86_64":
        return None
    for versions, table2_digests, simulate3_digests in RECORDS:
        if (np.__version__ == versions["numpy"] and scipy.__version__ == versions["scipy"]):
            return table2_digests, simulate3_digests
    return None


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _without_kp(text: str) -> bytes:
    """A CSV without the trailing K_p columns (kp, kp_unit, kp_source), written as before."""
    import csv
    import io

    from cloc_cli.io.formats.kp import KP_COLUMNS

    rows = list(csv.reader(io.StringIO(text)))
    assert tuple(rows[0][-len(KP_COLUMNS):]) == KP_COLUMNS
    out = io.StringIO()
    csv.writer(out, lineterminator="\n").writerows(r[:-len(KP_COLUMNS)] for r in rows)
    return out.getvalue().encode()


def _legacy_columns(text: str) -> bytes:
    """metrics.csv restricted to the columns it had before (the new command columns cut)."""
    import csv
    import io

    rows = list(csv.reader(io.StringIO(text)))
    keep = [rows[0].index(c) for c in LEGACY_METRIC_COLUMNS]
    # the name column now carries the display name (issue #9 item 9); the digests were recorded
    # with the file-safe one: compare in that form, so every number is still checked bit for bit
    name = rows[0].index("name")
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    for k, row in enumerate(rows):
        if k:
            row[name] = safe_name(row[name])
        w.writerow([row[i] for i in keep])
    return out.getvalue().encode()


@pytest.mark.skipif(_record() is None, reason="no digests recorded for this library build")
def test_cli_outputs_equal_the_recorded_ones(tmp_path, runner, cli_app):
    TABLE2_DIGESTS, SIMULATE3_DIGESTS = _record()  # noqa: N806
    res = runner.invoke(cli_app, ["table2", "--experiment", str(EXACT), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    folder = tmp_path / "table2"
    for name, digest in TABLE2_DIGESTS.items():
        data = (folder / name).read_bytes()
        if name == "metrics.csv":
            data = _legacy_columns(data.decode())
        if name == "table2.csv":  # the K_p columns (issue 19 item 5) cut: every old cell checked
            data = _without_kp(data.decode())
        assert _digest(data) == digest, name
    res = runner.invoke(cli_app, ["simulate", "--reference", "3", "--experiment", str(EXACT),
                                  "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    folder = tmp_path / "simulate" / "3"
    for name, digest in SIMULATE3_DIGESTS.items():
        data = (folder / name).read_bytes()
        if name == "metrics.csv":
            data = _legacy_columns(data.decode())
        assert _digest(data) == digest, name
    assert safe_name("CLOC-PI 1") == "CLOC-PI_1"
