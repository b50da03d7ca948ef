"""Bad input: exit code 2, one line naming file, key path, expected and found; no artifacts."""

from __future__ import annotations

import textwrap

import pytest

from ..conftest import PLANT

GOOD_BLOCKS = """
controller:
  blocks:
    - type: clegg
"""

CASES = {
    "unknown_top_key": ("name: x\nfoo: 1\n" + GOOD_BLOCKS, "foo", "unknown key"),
    "unknown_block_key": ("controller:\n  blocks:\n    - type: pi\n      f_i_hz: 15\n"
                          "      f_ii_hz: 3\n", "controller.blocks[0].f_ii_hz", "unknown key"),
    "wrong_type_string": ("controller:\n  blocks:\n    - type: pi\n      f_i_hz: 'abc'\n",
                          "controller.blocks[0].f_i_hz", "found 'abc'"),
    "wrong_type_list": ("controller:\n  blocks:\n    - type: lowpass1\n      f_hz: [1, 2]\n",
                        "controller.blocks[0].f_hz", "expected"),
    "gamma_out_of_range": ("controller:\n  blocks:\n    - type: clegg\n      gamma: 1.5\n",
                           "controller.blocks[0].gamma", "found 1.5"),
    "a_rho_out_of_range": ("controller:\n  blocks:\n    - type: cloc\n"
                           "      poles_hz: [10, 100]\n      zeros_hz: [20, 200]\n"
                           "      a_rho: [0.2, -1.2]\n      nonreset_poles_hz: [1e+4, 1e+4]\n",
                           "controller.blocks[0].a_rho[1]", "-1.2"),
    "matrix_shapes": ("controller:\n  blocks:\n    - type: reset_state_space\n"
                      "      A: [[-1, 0], [0, -2]]\n      B: [1, 0, 0]\n      C: [1, 0]\n"
                      "      a_rho: [0, 1]\n", "controller.blocks[0].B", "found 3"),
    "non_square_A": ("controller:\n  blocks:\n    - type: reset_state_space\n"
                     "      A: [[-1, 0], [0]]\n      B: [1, 0]\n      C: [1, 0]\n"
                     "      a_rho: [0, 1]\n", "controller.blocks[0].A", "square"),
    "a_rho_length_raw": ("controller:\n  blocks:\n    - type: reset_state_space\n"
                         "      A: [[-1, 0], [0, -2]]\n      B: [1, 0]\n      C: [1, 0]\n"
                         "      a_rho: [0.5]\n", "controller.blocks[0].a_rho", "found 1"),
    "a_rho_length_cloc": ("controller:\n  blocks:\n    - type: cloc\n"
                          "      poles_hz: [10, 100]\n      zeros_hz: [20, 200]\n"
                          "      a_rho: [0.2]\n      nonreset_poles_hz: [1e+4, 1e+4]\n",
                          "controller.blocks[0].a_rho", "found 1"),
    "improper_tf": ("controller:\n  blocks:\n    - type: transfer_function\n"
                    "      num: [1, 2, 3]\n      den: [1, 1]\n", "controller.blocks[0].num/den",
                    "proper"),
    "negative_frequency": ("controller:\n  blocks:\n    - type: lowpass1\n      f_hz: -5\n",
                           "controller.blocks[0].f_hz", "found -5"),
    "nan_frequency": ("controller:\n  blocks:\n    - type: lowpass1\n      f_hz: .nan\n",
                      "controller.blocks[0].f_hz", "nan"),
    "unknown_block_type": ("controller:\n  blocks:\n    - type: pid_magic\n",
                           "controller.blocks[0].type", "pid_magic"),
    "missing_key": ("controller:\n  blocks:\n    - type: pi\n", "controller.blocks[0].f_i_hz",
                    "missing"),
    "empty_blocks": ("controller:\n  blocks: []\n", "controller.blocks", "expected"),
    "kp_auto_without_plant": ("controller:\n  kp: auto\n  crossover_hz: 150\n  blocks:\n"
                              "    - type: clegg\n", "controller.kp", "plant"),
    "missing_plant_file": ("plant: nowhere.yaml\n" + GOOD_BLOCKS, "plant", "nowhere.yaml"),
    "band_reversed": ("controller:\n  blocks:\n    - type: cloc\n      alpha: -0.5\n      n: 2\n"
                      "      band_hz: [100, 10]\n      a_rho: [0, 0]\n",
                      "controller.blocks[0].band_hz", "f_l < f_h"),
    "cglp_overdetermined": ("controller:\n  blocks:\n    - type: cglp\n      order: 1\n"
                            "      f_r_hz: 50\n      f_ralpha_hz: 35\n      gamma: 0.1\n"
                            "      f_f_hz: 1500\n", "controller.blocks[0]", "exactly one"),
    "top_level_list": ("- 1\n- 2\n", "", "mapping"),
    "bad_yaml": ("controller: [unclosed\n", "line", "valid YAML"),
}


def _write(tmp_path, name, text):
    path = tmp_path / f"{name}.yaml"
    path.write_text(textwrap.dedent(text))
    return path


@pytest.mark.parametrize("case", list(CASES))
def test_bad_spec_exit_2_with_key_path(case, tmp_path, runner, cli_app):
    text, key_path, fragment = CASES[case]
    spec = _write(tmp_path, case, text)
    good = _write(tmp_path, "good", "name: good\n" + GOOD_BLOCKS)
    out = tmp_path / "out"
    result = runner.invoke(cli_app, ["bode", str(good), str(spec), "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = [ln for ln in result.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), result.output
    assert "Traceback" not in result.output
    assert str(spec) in lines[0]
    assert key_path in lines[0] and fragment in lines[0], lines[0]
    assert "expected" in lines[0] or "unknown key" in lines[0]
    assert not out.exists() or not any(out.rglob("*")), "partial artifacts left behind"


@pytest.mark.parametrize("args,fragment", [
    (["--freq", "-1"], "--freq"),
    (["--freq", "nan"], "--freq"),
    (["--freq", "0"], "--freq"),
    (["--harmonics", "1,x"], "--harmonics"),
    (["--harmonics", "0"], "--harmonics"),
    (["--fmin", "100", "--fmax", "10"], "--fmin"),
])
def test_bad_options_exit_2(args, fragment, tmp_path, runner, cli_app):
    good = _write(tmp_path, "good", "name: good\n" + GOOD_BLOCKS)
    out = tmp_path / "out"
    result = runner.invoke(cli_app, ["bode", str(good), "--out", str(out), *args])
    assert result.exit_code == 2, result.output
    assert fragment in result.output and "Traceback" not in result.output
    assert not out.exists() or not any(out.rglob("*"))


def test_missing_spec_file(tmp_path, runner, cli_app):
    result = runner.invoke(cli_app, ["bode", str(tmp_path / "nope.yaml"), "--out",
                                     str(tmp_path / "out")])
    assert result.exit_code == 2
    assert "nope.yaml" in result.output and "expected an existing file" in result.output


def test_bad_plant_spec(tmp_path, runner, cli_app):
    plant = _write(tmp_path, "plant", "plant:\n  type: transfer_function\n  num: [1, 2, 3]\n"
                   "  den: [1, 2]\n")
    good = _write(tmp_path, "good", "name: good\n" + GOOD_BLOCKS)
    result = runner.invoke(cli_app, ["bode", str(good), "--plant", str(plant), "--out",
                                     str(tmp_path / "out")])
    assert result.exit_code == 2
    assert str(plant) in result.output and "plant.num/den" in result.output


def test_yaml_1_1_float_gotcha_is_read_as_a_number(tmp_path):
    """REFERENCE.md: PyYAML reads 1.429e8 as a string; cloc's loader reads it as a float."""
    from cloc_cli.io.specs import load_plant

    p = _write(tmp_path, "plant", "plant:\n  type: transfer_function\n  num: [1.429e8]\n"
               "  den: [175.9, 7738, 1.361e6]\n  output_unit: um\n")
    ref = load_plant(PLANT)
    import numpy as np

    w = np.array([2 * np.pi * 150])
    assert load_plant(p).frequency_response(w) == pytest.approx(ref.frequency_response(w))


def test_a_kind_key_that_is_not_a_tuning_kind_is_an_unknown_key_not_a_tuning_spec(tmp_path):
    """A user writing ``kind: plant`` was told the file is "a tuning spec (kind: cloc or cglp);
    run it with cloc tune". Only ``kind: cloc`` / ``kind: cglp`` make a tuning spec; any other
    ``kind:`` is refused as the unknown key it is, with the file and the key."""
    from cloc_cli.errors import SpecError
    from cloc_cli.io.specs import load_plant, spec_kind

    assert spec_kind({"kind": "cloc"}) == spec_kind({"kind": "cglp"}) == "tuning"
    assert spec_kind({"kind": "plant", "plant": {"type": "transfer_function"}}) is None
    path = tmp_path / "mass.yaml"
    path.write_text("kind: plant\nname: mass\nplant:\n  type: transfer_function\n"
                    "  num: [1.0]\n  den: [2.0, 0.0, 0.0]\n")
    with pytest.raises(SpecError) as err:
        load_plant(path)
    text = str(err.value)
    assert "mass.yaml" in text and "unknown key 'kind'" in text and "cloc tune" not in text
