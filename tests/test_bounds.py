"""Model-constant bounds: closed forms on a 2R arm, consistency, reproducibility, files and CLI."""

from __future__ import annotations

import json
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from pa10_tuning.bounds import (
    CONSTANT_ORDER,
    ConfigurationDomain,
    ModelBounds,
    SamplingOptions,
    compute_model_bounds,
    evaluate,
)
from pa10_tuning.cli import main
from pa10_tuning.errors import DomainError, InputError, SchemaError
from pa10_tuning.model import ArmModel
from pa10_tuning.robot import load_robot

PLANAR_2R = Path(__file__).parent / "data" / "planar_2r"
FAST = {"refine_starts": 2, "refine_evaluations": 150, "progress": False}


@pytest.fixture(scope="module")
def pa10_bounds(pa10) -> ModelBounds:
    return compute_model_bounds(pa10, options=SamplingOptions(samples=3000, seed=0, workers=1, **FAST))


@pytest.fixture(scope="module")
def planar():
    return load_robot(PLANAR_2R)


def planar_closed_forms(q1: np.ndarray, q2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(q) eigenvalues and |g(q)| of the 2R arm in tests/data/planar_2r, from the textbook closed form."""
    m1, lc1, i1, l1, m2, lc2, i2, g0 = 1.0, 0.5, 0.1, 1.0, 0.8, 0.4, 0.05, 9.81
    c2 = np.cos(q2)
    m11 = i1 + i2 + m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2)
    m12 = i2 + m2 * (lc2**2 + l1 * lc2 * c2)
    m22 = np.full_like(m11, i2 + m2 * lc2**2)
    mass = np.stack([np.stack([m11, m12], -1), np.stack([m12, m22], -1)], -2)
    g1 = -g0 * ((m1 * lc1 + m2 * l1) * np.cos(q1) + m2 * lc2 * np.cos(q1 + q2))
    g2 = -g0 * m2 * lc2 * np.cos(q1 + q2)
    return np.linalg.eigvalsh(mass), np.hypot(g1, g2)


def test_planar_2r_bounds_match_closed_form_extremes(planar):
    # Independent computation: the closed forms on a fine grid over the box.
    bounds = compute_model_bounds(planar, options=SamplingOptions(samples=2000, seed=3, workers=1, **FAST))
    q1, q2 = np.meshgrid(np.linspace(-np.pi, np.pi, 721), np.linspace(0.3, 2.8, 501))
    eigenvalues, gravity = planar_closed_forms(q1, q2)
    assert pytest.approx(eigenvalues[..., 0].min(), rel=1e-6) == bounds.constants["lambda_min_M"].refined
    assert pytest.approx(eigenvalues[..., 1].max(), rel=1e-6) == bounds.constants["lambda_max_M"].refined
    assert pytest.approx(gravity.max(), rel=1e-6) == bounds.constants["k_g"].refined
    assert bounds.value("lambda_min_M") == pytest.approx(bounds.constants["lambda_min_M"].refined / 1.1)
    assert bounds.value("k_g") == pytest.approx(bounds.constants["k_g"].refined * 1.1)


def test_refinement_never_loses_and_values_carry_the_safety_factor(pa10_bounds):
    for name in CONSTANT_ORDER:
        c = pa10_bounds.constants[name]
        if c.spec.kind == "sup":
            assert c.refined >= c.sampled
            assert c.value == pytest.approx(c.refined * c.safety_factor, rel=1e-15)
        else:
            assert c.refined <= c.sampled
            assert c.value == pytest.approx(c.refined / c.safety_factor, rel=1e-15)
        assert len(c.at_q) == 7 and c.value > 0


def test_derived_constants_and_brackets(pa10_bounds):
    c = pa10_bounds.constants
    assert c["k_M"].value == c["lambda_max_M"].value  # Eq. (10): k_M = λmax{M} exactly (docs/theory.md W11)
    speed = pa10_bounds.domain.joint_speed_bound_rad_s
    assert speed == pytest.approx(np.linalg.norm([0.995, 0.995, 1.99, 1.99, 6.2832, 6.2832, 6.2832]))
    assert c["k_dJp"].value == pytest.approx(c["k_dJp_rate"].value * speed)
    for name in ("k_C", "k_H", "k_dJp_rate"):
        assert 0 < c[name].lower_estimate <= c[name].refined
    assert c["k_Jp"].refined <= 1 / pa10_bounds.domain.s_min + 1e-12  # docs/theory.md §7: k_Jp <= 1/s_min
    assert pa10_bounds.checks["k_dJp_rate_within_D13"]  # docs/theory.md (D13), c_n = sqrt(2) for n > m


def test_values_bound_fresh_configurations(pa10, pa10_bounds):
    # Configurations the sampler never saw: every sup-constant's value is above them, λmin{M} below.
    arm = ArmModel(pa10)
    rng = np.random.default_rng(12345)
    domain = pa10_bounds.domain
    q = domain.lower_rad + (domain.upper_rad - domain.lower_rad) * rng.random((1500, 7))
    fresh = evaluate(arm, q, domain)
    for name, values in fresh.values.items():
        finite = values[np.isfinite(values)]
        if name == "lambda_min_M":
            assert finite.min() >= pa10_bounds.value(name)
        else:
            assert finite.max() <= pa10_bounds.value(name), name


def test_same_seed_same_numbers_with_one_or_two_workers(pa10, pa10_bounds):
    again = compute_model_bounds(pa10, options=SamplingOptions(samples=3000, seed=0, workers=2, **FAST))
    assert again.workers == 2
    assert again.to_json()["constants"] == pa10_bounds.to_json()["constants"]
    assert again.admissible_samples == pa10_bounds.admissible_samples


def test_another_seed_gives_other_samples(pa10):
    options = SamplingOptions(samples=500, seed=1, workers=1, refine_starts=0, progress=False)
    other = compute_model_bounds(pa10, options=options)
    assert (
        other.constants["k_g"].sampled_at_q
        != compute_model_bounds(
            pa10, options=SamplingOptions(samples=500, seed=2, workers=1, refine_starts=0, progress=False)
        )
        .constants["k_g"]
        .sampled_at_q
    )


def test_memory_does_not_grow_with_sample_count(planar):
    def peak(samples: int) -> int:
        tracemalloc.start()
        compute_model_bounds(
            planar, options=SamplingOptions(samples=samples, batch_size=512, workers=1, refine_starts=0, progress=False)
        )
        _, top = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return top

    small, large = peak(2048), peak(16384)
    assert large < 1.25 * small


def test_json_document_has_the_documented_keys(pa10_bounds, tmp_path):
    path = pa10_bounds.save(tmp_path / "bounds.json")
    document = json.loads(path.read_text())
    assert document["schema"] == "pa10_tuning.model_bounds" and document["schema_version"] == 1
    assert set(document["constants"]) == {
        "lambda_min_M", "lambda_max_M", "k_M", "k_C", "k_g", "k_J", "k_Jp", "k_H", "k_dJp_rate", "k_dJp"
    }  # fmt: skip
    for record in document["constants"].values():
        assert {"value", "unit", "sampled", "refined", "safety_factor", "at_q"} <= set(record)
    assert document["robot"]["model_hash"].startswith("sha256:")
    assert document["sampling"]["samples"] == 3000 and document["sampling"]["seed"] == 0
    assert {"q_lower_rad", "q_upper_rad", "s_min", "c_min", "joint_speed_bound_rad_s"} <= set(document["domain"])
    assert {"pin", "numpy", "python"} <= set(document["versions"])
    assert document["wall_time_s"] > 0
    assert "Sampled bounds" in document["statement"]
    loaded = ModelBounds.load(path)
    assert loaded.to_json() == document


def test_panda_bounds(panda):
    bounds = compute_model_bounds(panda, options=SamplingOptions(samples=1000, seed=0, workers=1, **FAST))
    assert bounds.robot["name"] == "panda" and bounds.admissible_samples > 0
    assert bounds.value("lambda_max_M") > bounds.value("lambda_min_M") > 0


def test_no_admissible_sample_is_a_domain_error(planar):
    with pytest.raises(DomainError, match=r"s_min = 50.0: expected at most .*the largest sigma_min\(J\)"):
        compute_model_bounds(
            planar, ConfigurationDomain.for_robot(planar, s_min=50.0), SamplingOptions(100, progress=False)
        )


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"samples": 0}, "samples = 0: expected a positive whole number"),
        ({"samples": -5}, "samples = -5: expected a positive whole number"),
        ({"safety_factor": 0.9}, "safety_factor = 0.9: expected a number >= 1"),
    ],
)
def test_bad_sampling_options(options, message):
    with pytest.raises(InputError, match=message):
        SamplingOptions(**options)


def test_bounds_file_of_wrong_schema(tmp_path):
    path = tmp_path / "other.json"
    path.write_text(json.dumps({"schema": "something.else"}))
    with pytest.raises(SchemaError, match=r"schema = 'something\.else'"):
        ModelBounds.load(path)


def test_cli_bounds_writes_the_file_and_prints_the_table(tmp_path, capsys):
    out = tmp_path / "b.json"
    code = main(["bounds", "--robot", str(PLANAR_2R), "--samples", "600", "--workers", "1", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "SAMPLED bounds" in printed and "lambda_min_M" in printed and f"wrote {out}" in printed
    document = json.loads(out.read_text())
    assert document["robot"]["name"] == "planar_2r" and document["sampling"]["samples"] == 600


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--samples", "0"], "--samples = 0: expected a positive whole number"),
        (["--samples", "200", "--s-min", "50"], "--s-min = 50.0: expected at most"),
        (["--robot", "/no/such/arm.urdf"], "robot = '/no/such/arm.urdf': expected an existing URDF"),
        (["--samples", "many"], "argument --samples: invalid int value: 'many'"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line_and_no_file(tmp_path, capsys, arguments, message):
    out = tmp_path / "b.json"
    robot = [] if "--robot" in arguments else ["--robot", str(PLANAR_2R)]
    assert main(["bounds", *robot, "--workers", "1", "--out", str(out), *arguments]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_cli_malformed_sidecar_exits_2(tmp_path, capsys):
    folder = tmp_path / "arm"
    folder.mkdir()
    (folder / "planar_2r.urdf").write_bytes((PLANAR_2R / "planar_2r.urdf").read_bytes())
    (folder / "robot.yaml").write_text("urdf: planar_2r.urdf\ntask_coordinates: [x, q]\n")
    out = tmp_path / "b.json"
    assert main(["bounds", "--robot", str(folder), "--out", str(out)]) == 2
    assert "task_coordinates = ['x', 'q']: expected distinct names" in capsys.readouterr().err
    assert not out.exists()
