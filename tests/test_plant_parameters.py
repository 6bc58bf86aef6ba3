"""Parameters: derived values, JSON round trip, and every bad value rejected by name."""

import dataclasses
import json

import numpy as np
import pytest

from lfjc_opt import (
    InputKindError,
    LfjcError,
    ParameterError,
    Parameters,
    ShapeError,
    c2d_zoh,
    observability_rank,
    stability,
    state_space,
)
from lfjc_opt.model.linear import StateSpace
from lfjc_opt.rig.parameters import BEQ_IP02


def test_without_extra_weight():
    p = Parameters.handout(extra_weight=False)
    assert p.Beq1 == BEQ_IP02 and p.Mc == pytest.approx(Parameters().Mc - 0.37)


def test_replace_gives_changed_rig():
    p = dataclasses.replace(Parameters.handout(), Ks=200.0)
    assert state_space(p).A[2, 0] == pytest.approx(-200.0 / p.Mc)


def test_json_round_trip(tmp_path):
    p = Parameters(Ks=123.0, Fcoul1=0.4, v_max=6.0)
    p.save(tmp_path / "rig.json")
    assert Parameters.load(tmp_path / "rig.json") == p


def test_partial_json_keeps_defaults(tmp_path):
    (tmp_path / "rig.json").write_text(json.dumps({"Ks": 90.0}))
    p = Parameters.load(tmp_path / "rig.json")
    assert p.Ks == 90.0 and p.Beq2 == Parameters().Beq2


def test_mass_split_is_configurable():
    p = Parameters(M_cart_LFJ=0.3, M_extra_weight_LFJ=0.085, M_spring=0.045, M_spring_connecting_piece=0.05)
    assert p.Mc2 == pytest.approx(Parameters().Mc2)


@pytest.mark.parametrize("field, value", [
    ("M_cart_IP02", 0.0), ("M_cart_LFJ", -0.1), ("Ks", 0.0), ("Ks", -5.0), ("Rm", float("nan")),
    ("Beq2", -1.0), ("v_max", 0.0), ("eta_g", 1.5), ("r_mp", float("inf")),
])
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ParameterError, match=field):
        Parameters(**{field: value})


def test_negative_or_vanishing_total_mass_rejected():
    with pytest.raises(ParameterError, match="Mc2 must be at least 0.001 kg"):
        Parameters(Mc2_offset=-1.0)
    # a load cart of 1e-300 kg: the model would divide by it (poles of 1e80 1/s)
    with pytest.raises(ParameterError, match=r"M_cart_LFJ must be in range, within \[0.001, 50\] kg"):
        Parameters(M_cart_LFJ=1e-300)
    with pytest.raises(ParameterError, match="Mc2 must be at least 0.001 kg"):
        Parameters(Mc2_offset=1e-300 - Parameters().Mc2)
    assert Parameters(M_cart_LFJ=0.001).M_cart_LFJ == 0.001   # the lightest cart allowed


def test_bools_and_strings_are_not_numbers():
    from lfjc_opt.checks import as_vector, require_finite, require_positive

    for value in (True, "160", b"1", np.bool_(True)):
        with pytest.raises(ParameterError, match="must be a number"):
            require_finite("x", value)
        with pytest.raises(ParameterError, match="must be a number"):
            require_positive("x", value)
    for value in ([1.0, True], ["1", "2"], np.array([True, False]), "1.5"):
        with pytest.raises(ShapeError, match="must be numeric"):
            as_vector(value, None, "v")
    assert require_finite("x", np.float32(2.5)) == 2.5 and require_finite("x", 3) == 3.0
    assert as_vector([1, 2.5], 2, "v").tolist() == [1.0, 2.5]


def test_unknown_json_key_lists_valid_ones(tmp_path):
    (tmp_path / "rig.json").write_text(json.dumps({"Kss": 90.0}))
    with pytest.raises(ParameterError, match=r"unknown parameter\(s\) \['Kss'\]; valid names: Rm"):
        Parameters.load(tmp_path / "rig.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ParameterError, match="not valid JSON"):
        Parameters.load(tmp_path / "bad.json")


def test_errors_are_value_errors():
    assert issubclass(LfjcError, ValueError)
    with pytest.raises(ValueError):
        Parameters(Ks=-1)


def test_unknown_input_kind():
    with pytest.raises(InputKindError, match="'current'.*voltage, force"):
        state_space(input="current")


@pytest.mark.parametrize("C", [[[1, 0, 0]], [1, 0], [[1, 0, 0, 0, 0]]])
def test_wrong_output_matrix_shape(C):
    with pytest.raises(ShapeError, match=r"C must have shape \('any', 4\)"):
        observability_rank(state_space(), C)


def test_bad_sample_time():
    m = state_space()
    for Ts in (0.0, -0.01, float("nan")):
        with pytest.raises(ParameterError, match="Ts"):
            c2d_zoh(m.A, m.B, Ts)
    with pytest.raises(ShapeError, match="square"):
        c2d_zoh(np.ones((4, 3)), m.B, 0.01)


def test_stability_verdicts_for_other_systems():
    def verdict(A):
        return stability(StateSpace(np.array(A, float), np.ones((2, 1)), np.eye(2), np.zeros((2, 1))))
    assert verdict([[-1, 0], [0, -2]]).verdict == "asymptotically stable"
    assert verdict([[1, 0], [0, -2]]).verdict == "unstable"
    assert "Jordan" in verdict([[0, 1], [0, 0]]).reason
    assert verdict([[0, 1], [-4, 0]]).verdict == "marginally stable"
