"""The paper's whole flow from Python: the library calls behind `make paper`'s CLI lines.

Run as ``python docs/api_flow.py OUT``; `make paper` runs it into ``results/api`` and checks that
every CSV equals the one the CLI wrote (``python docs/api_flow.py --compare results/api results``).
"""

import sys
from pathlib import Path

import cloc_cli as cloc

PAPER = [f"configs/controllers/{n}.yaml"
         for n in ("pid", "cglp_pid", "cglp_pi", "cloc_pi_1", "cloc_pi_2")]


def flow(out: str) -> None:
    bode = cloc.bode(PAPER, plant="configs/plant/spyder.yaml")        # DF/HOSIDF, loop summary
    print(bode)
    for row in bode.rows():                                           # summary.csv as dicts
        print(f"  {row['name']:>10}: PM {row['phase_margin_deg']:.2f} deg")
    bode.save(out)

    tuned = cloc.tune("configs/tuning/cglp_pi_loop.yaml")              # CgLp tuning on the loop
    print(tuned)
    tuned.save(out)

    table = cloc.table2()                                             # Table II, testbed
    print(table)
    table.save(out)

    with cloc.single_blas_thread():   # as the CLI runs every command (one BLAS thread)
        pred = cloc.predict(validate=True, references=True)            # closed-loop steady state
    print(pred)
    pred.save(out)

    stab = cloc.check_stability(PAPER, plant="configs/plant/spyder.yaml", seed=0)
    print(stab)
    stab.save(out)

    exp = cloc.export(verify=True)                                     # C99 / JSON / MATLAB
    print(exp)
    exp.save(out)


#: CLI folders the flow is compared with (API folder -> CLI folder, both under their OUT).
COMPARED = ("bode", "tune/cglp_pi_loop", "table2", "predict", "stability", "export")


def compare(api_out: str, cli_out: str) -> int:
    """Count CSVs that differ between the two output trees (timing files excepted)."""
    bad = 0
    for sub in COMPARED:
        for path in sorted((Path(api_out) / sub).rglob("*.csv")):
            if path.name == "timing.csv":
                continue
            other = Path(cli_out) / path.relative_to(api_out)
            if not other.is_file() or other.read_bytes() != path.read_bytes():
                print(f"differs: {path} vs {other}")
                bad += 1
    return bad


if __name__ == "__main__":
    if sys.argv[1] == "--compare":
        n = compare(sys.argv[2], sys.argv[3])
        print(f"api flow: {'all CSVs equal the CLI files' if n == 0 else f'{n} CSVs differ'}")
        sys.exit(1 if n else 0)
    flow(sys.argv[1])
