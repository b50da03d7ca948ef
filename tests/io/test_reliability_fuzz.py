"""Issue #10: fuzz test of the spec loader. Random YAML documents and mutations of the shipped
specs must load (exit 0) or fail with one ClocError line (exit 2: the CLI prints exactly that
message), never another exception, within a time and memory bound per document.

Deterministic: hypothesis runs derandomised (a fixed seed per test), with no example database.
"""

from __future__ import annotations

import re
import resource
import time
import warnings
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cloc_cli import ClocError
from cloc_cli.io.specs import load_controller, load_experiment, load_plant, load_tuning_spec

from .._reliability import CONFIGS, assert_one_error_line

#: Loader of each shipped spec folder (configs/references.yaml is read through an experiment).
LOADERS = {"controllers": load_controller, "examples": load_controller, "plant": load_plant,
           "tuning": load_tuning_spec, "experiments": load_experiment}
SHIPPED = sorted((p, LOADERS[p.parent.name]) for p in CONFIGS.glob("*/*.yaml")
                 if p.parent.name in LOADERS)
#: Bounds per document: wall time (s) and growth of this process's peak RSS (MiB).
MAX_SECONDS = 10.0
MAX_RSS_GROWTH_MIB = 300.0
FUZZ = settings(derandomize=True, database=None, deadline=None, max_examples=150,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

#: Keys that appear in specs (so random documents reach the validators, not only "unknown key").
KEYS = sorted({"name", "description", "plant", "controller", "blocks", "type", "kp",
               "crossover_hz", "f_i_hz", "f_hz", "gamma", "a_rho", "poles_hz", "zeros_hz",
               "band_hz", "alpha", "beta", "n", "kind", "step", "points", "top", "num", "den",
               "output_unit", "file", "A", "B", "C", "D", "order", "f_r_hz", "f_ralpha_hz",
               "references", "sample_rate_hz", "seed", "runs", "duration_s", "damping"})
TYPES = ["gain", "pi", "lead_lag", "lowpass1", "lowpass2", "transfer_function", "clegg",
         "gfore", "gsore", "cglp", "cloc", "reset_state_space", "frf", "cloc", "cglp"]
NUMBERS = ["0", "-1", "1", "0.5", "1e+308", "-1e+308", "1e-320", ".nan", "-.inf", ".inf",
           "0x10", "1:30", "1_000", "017", "0o17", "1e400", "9" * 40, "-0.0", "150", "2e+9"]


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def _check(path: Path, loader) -> None:
    """Load ``path`` like the CLI does: success, or exactly one bounded error line."""
    rss0 = _peak_rss_mib()
    t0 = time.perf_counter()
    try:
        loader(path)
    except ClocError as err:
        assert_one_error_line(f"error: {err}\n", only=True)
        assert len(str(err)) < 1000, str(err)[:300]
    seconds = time.perf_counter() - t0
    assert seconds < MAX_SECONDS, f"{seconds:.1f} s for {path.read_text()[:200]!r}"
    assert _peak_rss_mib() - rss0 < MAX_RSS_GROWTH_MIB


scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**30, 10**30),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=20), st.sampled_from(TYPES), st.sampled_from(KEYS))
documents = st.recursive(
    scalars,
    lambda inner: st.one_of(st.lists(inner, max_size=6),
                            st.dictionaries(st.one_of(st.sampled_from(KEYS), st.text(max_size=8)),
                                            inner, max_size=6)),
    max_leaves=40)


@FUZZ
@given(doc=documents, loader=st.sampled_from(sorted(set(LOADERS.values()),
                                                    key=lambda f: f.__name__)))
def test_random_documents(doc, loader, tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "doc.yaml"
    path.write_text(yaml.safe_dump(doc, allow_unicode=True))
    _check(path, loader)


def _mutate(text: str, data: st.DataObject) -> str:
    lines = text.splitlines(keepends=True) or [""]
    op = data.draw(st.sampled_from(["delete", "insert", "number", "duplicate", "swap", "indent",
                                    "misspell", "bomb", "nest", "type", "truncate"]))
    i = data.draw(st.integers(0, max(0, len(lines) - 1)))
    if op == "delete":
        a = data.draw(st.integers(0, len(text)))
        return text[:a] + text[a + data.draw(st.integers(0, 40)):]
    if op == "insert":
        a = data.draw(st.integers(0, len(text)))
        junk = data.draw(st.text(alphabet=":-[]{}&*!|>'\"#%@,?\n\t 0123456789abcxyz.",
                                 max_size=12))
        return text[:a] + junk + text[a:]
    if op == "number":
        spans = [m.span() for m in re.finditer(r"(?<![\w.])-?\d[\d.e+]*", text)]
        if not spans:
            return text
        a, b = data.draw(st.sampled_from(spans))
        return text[:a] + data.draw(st.sampled_from(NUMBERS)) + text[b:]
    if op == "duplicate":
        return "".join(lines[:i + 1] + lines[i:])
    if op == "swap":
        j = data.draw(st.integers(0, len(lines) - 1))
        lines[i], lines[j] = lines[j], lines[i]
        return "".join(lines)
    if op == "indent":
        lines[i] = data.draw(st.sampled_from(["", " ", "  ", "    ", "\t"])) + lines[i].lstrip()
        return "".join(lines)
    if op == "misspell":
        keys = re.findall(r"^\s*-?\s*([a-z_]+):", text, re.M)
        if not keys:
            return text
        key = data.draw(st.sampled_from(keys))
        return text.replace(f"{key}:", f"{key}{data.draw(st.sampled_from(['z', 's', '_']))}:", 1)
    if op in ("bomb", "nest"):
        # the cases: an alias bomb or deep nesting as the value of a known key
        spans = [m.span() for m in re.finditer(r"(?<=: )-?\d[\d.e+]*$", text, re.M)]
        if not spans:
            return text
        a, b = data.draw(st.sampled_from(spans))
        if op == "nest":
            depth = data.draw(st.sampled_from([3, 40, 400, 1500]))
            return text[:a] + "[" * depth + "]" * depth + text[b:]
        anchors = "x0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
            f"x{k}: &a{k} [" + ", ".join([f"*a{k - 1}"] * 10) + "]\n" for k in range(1, 8))
        return anchors + text[:a] + "*a7" + text[b:]
    if op == "type":
        return text.replace("type: ", f"type: {data.draw(st.sampled_from(TYPES))}", 1)
    return text[:data.draw(st.integers(0, len(text)))]


@FUZZ
@given(spec=st.sampled_from(SHIPPED), data=st.data())
def test_mutated_shipped_specs(spec, data, tmp_path_factory):
    path, loader = spec
    folder = tmp_path_factory.mktemp("fuzz")
    text = path.read_text()
    for _ in range(data.draw(st.integers(1, 3))):
        text = _mutate(text, data)
    # relative references (plant:, controller:, references:) resolve as from the original
    target = folder / path.parent.name / path.name
    target.parent.mkdir(parents=True)
    target.write_text(text)
    for sub in ("plant", "controllers", "references.yaml"):
        link = folder / sub
        if not link.exists():
            link.symlink_to(CONFIGS / sub)
    _check(target, loader)


# ---------------------------------------------------------------- experiment specs, bode options

EXPERIMENTS = sorted(p for p in CONFIGS.glob("experiments/*.yaml"))
#: Keys and values of experiment specs (so mutations reach the experiment validators).
EXPERIMENT_VALUES = ["sample_rate_hz: 1e9", "sample_rate_hz: -8000", "sample_rate_hz: .nan",
                     "computation_delay_samples: -3", "computation_delay_samples: 1e9",
                     "encoder_resolution_nm: 0", "seed: -1", "seed: 1e300",
                     "duration_s: 1e12", "anti_windup: maybe", "min: 3", "max: -3",
                     "references: /dev/zero", "references: ../nope.yaml", "truth: plant.yaml",
                     "controller_discretisation: euler", "amplitude_um: -1"]


@FUZZ
@given(spec=st.sampled_from(EXPERIMENTS), data=st.data())
def test_mutated_experiment_specs(spec, data, tmp_path_factory):
    """Issue 22: experiment specs, mutated and with out-of-range values of their own keys,
    load or fail with one line, bounded."""
    folder = tmp_path_factory.mktemp("fuzz")
    text = spec.read_text()
    for _ in range(data.draw(st.integers(1, 3))):
        if data.draw(st.booleans()):
            text = _mutate(text, data)
        else:
            line = data.draw(st.sampled_from(EXPERIMENT_VALUES))
            key = line.split(":")[0]
            pattern = re.compile(rf"^(\s*){re.escape(key)}:.*$", re.M)
            text = (pattern.sub(lambda m, line=line: m.group(1) + line, text, count=1)
                    if pattern.search(text) else text + line + "\n")
    target = folder / "experiments" / spec.name
    target.parent.mkdir(parents=True)
    target.write_text(text)
    for sub in ("plant", "controllers", "references.yaml"):
        (folder / sub).symlink_to(CONFIGS / sub)
    _check(target, load_experiment)


#: Option values for ``cloc bode``: valid, edge and nonsense ones.
BODE_OPTIONS = {
    "--harmonics": ["1", "1,3", "1,3,5,7,9,11", "0", "-1", "1,,3", "x", "1e3", "3,3,1", "",
                    "999999999999999999999", "1;3"],
    "--freq": ["150", "30", "1e-300", "1e300", "0", "-5", "nan", "inf", "abc", "1e-5", "7e3"],
    "--fmin": ["1", "0", "-1", "1e-300", "nan", "20000", "abc"],
    "--fmax": ["1e4", "1", "0.5", "1e300", "inf", "nan"],
    "--points": ["2", "1", "0", "-3", "50", "abc", "2000000", "1e3", str(10**12)],
}
#: CPU seconds (in-process run: process time is the run's own work, whatever the machine's load)
BODE_MAX_SECONDS = 20.0


@settings(derandomize=True, database=None, deadline=None, max_examples=40,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(options=st.dictionaries(st.sampled_from(sorted(BODE_OPTIONS)), st.data(), max_size=3),
       spec=st.sampled_from(["pid.yaml", "cloc_pi_1.yaml"]), data=st.data())
def test_random_bode_options(options, spec, data, tmp_path_factory):
    """Issue 22: random ``cloc bode`` option values exit 0 or exit 2 with one line, within a
    time and memory bound (the run-size estimate refuses what would not be)."""
    from typer.testing import CliRunner

    from cloc_cli.cli import app

    args = ["bode", str(CONFIGS / "controllers" / spec), "--no-figures"]
    for flag in options:
        args += [flag, data.draw(st.sampled_from(BODE_OPTIONS[flag]))]
    out = tmp_path_factory.mktemp("bode")
    rss0 = _peak_rss_mib()
    t0 = time.process_time()
    with warnings.catch_warnings(record=True) as raw:
        warnings.simplefilter("always")
        res = CliRunner().invoke(app, [*args, "--out", str(out)])
    seconds = time.process_time() - t0
    # a raw Python warning (numpy overflow, ...) would reach the user's terminal as source lines
    assert not [w for w in raw if issubclass(w.category, RuntimeWarning)], \
        (args, [str(w.message) for w in raw])
    assert res.exit_code in (0, 2), (args, res.output[-500:], res.exception)
    if res.exit_code == 2 and "Usage: " in res.output:  # click's own contract for bad syntax
        assert "Traceback" not in res.output
        assert sum(ln.startswith("Error: ") for ln in res.output.splitlines()) == 1
    elif res.exit_code == 2:
        assert_one_error_line(res.output, only=False)
        assert not (out / "bode").exists() or not any((out / "bode").iterdir())
    assert seconds < BODE_MAX_SECONDS, (args, seconds)
    assert _peak_rss_mib() - rss0 < 1500.0, args


@pytest.mark.parametrize("option, value, code", [("--freq", "1e300", 2), ("--fmax", "1e300", 2),
                                                 ("--freq", "1e12", 0)])
def test_bode_frequencies_beyond_the_arithmetic_are_refused(option, value, code, tmp_path):
    """Issue 22 (raw warnings): ``--freq 1e300`` / ``--fmax 1e300`` overflowed ``omega**2`` in
    the DF and printed numpy RuntimeWarning source lines (exit 0); now one line naming the
    option and the bound (1e12 Hz), and the bound itself evaluates without a raw warning."""
    from typer.testing import CliRunner

    from cloc_cli.cli import app

    with warnings.catch_warnings(record=True) as raw:
        warnings.simplefilter("always")
        res = CliRunner().invoke(app, ["bode", str(CONFIGS / "controllers" / "cloc_pi_1.yaml"),
                                       option, value, "--no-figures", "--out", str(tmp_path)])
    assert res.exit_code == code, res.output
    assert not [w for w in raw if issubclass(w.category, RuntimeWarning)]
    if code == 2:
        assert_one_error_line(res.output, only=False)
        assert option in res.output and "1e+12" in res.output
