"""Random fields of f_n (latticefrac.fields, issue 14): marginals, correlation, seeds, the scene
parameters, the problem's (m, g) strength factor and its recording.

Sampling errors, stated where each tolerance is set: Z is the underlying standard Gaussian field,
l the correlation length, A the domain's area, N the points, MODE_NO = 1000 GSTools modes."""

import dataclasses
import math

import numpy as np
import pytest

from latticefrac import fields, generate
from latticefrac.elements import build_element_geometry
from latticefrac.errors import InputError
from latticefrac.fields import RandomField, sample_field, standard_gaussian, to_marginal
from latticefrac.fracture import FractureProblem, check_element_size, local_strength
from latticefrac.scenes import get
from latticefrac.scenes.fracture import field_summary, panel_problem, tension_problem
from latticefrac.scenes.params import FIELD_MARGINALS, FIELD_MODELS, DirectTensionParams, TensionParams

LENGTH = 2.0  # mm
SEEDS = (11, 12, 13, 14)


def _scattered(n: int = 10_000, side: float = 200 * LENGTH) -> np.ndarray:
    return np.random.default_rng(0).uniform(0.0, side, size=(n, 2))


def _grid(n: int = 100, spacing: float = LENGTH / 2) -> np.ndarray:
    x = np.arange(n) * spacing
    xx, yy = np.meshgrid(x, x, indexing="ij")
    return np.c_[xx.ravel(), yy.ravel()]


def test_marginals_have_mean_one_and_the_asked_cov():
    """The transforms alone, on 10^6 independent normals: the sample mean of X has sd cov / 1000
    (<= 3e-4 here) and the sample cov a relative sd of about sqrt((kurtosis - 1) / 4N) (<= 1e-3
    for these marginals); tolerances are 5 sd."""
    z = np.random.default_rng(1).standard_normal(1_000_000)
    for marginal in fields.MARGINALS:
        for cov in (0.1, 0.3):
            x = to_marginal(z, cov, marginal)
            assert (x > 0).all(), marginal
            assert abs(x.mean() - 1.0) < 5 * cov / 1000, (marginal, cov, x.mean())
            assert abs(x.std() / x.mean() / cov - 1.0) < 5e-3, (marginal, cov, x.std() / x.mean())
    assert fields.weibull_shape(0.2) == pytest.approx(5.7974, abs=1e-3)  # Weibull tables: cov 0.2 at k 5.80
    np.testing.assert_array_equal(to_marginal(z[:10], 0.0, "weibull"), np.ones(10))


@pytest.fixture(scope="module")
def pooled_z() -> np.ndarray:
    """Z at ``_scattered()`` for each of SEEDS, concatenated."""
    pts = _scattered()
    return np.concatenate([standard_gaussian(RandomField(0.2, LENGTH, seed), pts) for seed in SEEDS])


@pytest.mark.parametrize("marginal", FIELD_MARGINALS)
def test_field_mean_and_cov_match_what_was_asked(marginal, pooled_z):
    """N = 10^4 points scattered over a square of side 200 l (about 2 l apart: nearly independent),
    four seeds pooled. Mean of Z: sd sqrt((1/N + 4 l^2 / A) / 4) = 0.007 in theory (the Gaussian
    model's rho integrates to 4 l^2), so 0.0014 on the mean of X (cov 0.2); measured over four
    other groups of four seeds: 0.0025. The variance of one realisation has a relative sd of about
    sqrt(2/N + 1/MODE_NO) = 0.035 (GSTools' randomisation method), so 0.009 on the pooled cov;
    measured: 0.011. Tolerances: 4 x the measured sd, 0.01 on the mean and 4.5 % on the cov."""
    values = to_marginal(pooled_z, 0.2, marginal)
    np.testing.assert_array_equal(
        values[:50], sample_field(RandomField(0.2, LENGTH, SEEDS[0], marginal), _scattered()[:50])
    )
    stats = fields.field_statistics(values)
    assert abs(stats["mean"] - 1.0) < 0.01, stats
    assert abs(stats["cov"] / 0.2 - 1.0) < 0.045, stats
    assert stats["min"] > 0


@pytest.mark.parametrize("model", FIELD_MODELS)
def test_correlation_at_the_correlation_length_matches_the_model(model):
    """Z on a 100 x 100 grid of spacing l / 2 (side 50 l), the correlation at lag l (two grid
    steps, along x and y) pooled over four seeds: its sd, measured over six groups of four seeds
    for each model, is 0.015; tolerance 0.06 (4 sd). rho(l) is exp(-1) for exponential, exp(-pi/4)
    for gaussian (GSTools' scaling, len_scale = correlation_length)."""
    pts = _grid()
    estimates = []
    for seed in SEEDS:
        z = standard_gaussian(RandomField(0.2, LENGTH, seed, model=model), pts).reshape(100, 100)
        zc = z - z.mean()
        lagged = 0.5 * (np.mean(zc[2:] * zc[:-2]) + np.mean(zc[:, 2:] * zc[:, :-2]))
        estimates.append(lagged / zc.var())
    expected = float(RandomField(0.2, LENGTH, 1, model=model).correlation(LENGTH))
    known = {"exponential": math.exp(-1.0), "gaussian": math.exp(-math.pi / 4)}
    if model in known:
        assert expected == pytest.approx(known[model], rel=1e-12)
    assert abs(np.mean(estimates) - expected) < 0.06, (model, estimates, expected)


def test_same_seed_same_field_other_seed_other_field():
    pts = _scattered(2000, 50.0)
    a = sample_field(RandomField(0.2, LENGTH, 3), pts)
    np.testing.assert_array_equal(a, sample_field(RandomField(0.2, LENGTH, 3), pts))
    b = sample_field(RandomField(0.2, LENGTH, 4), pts)
    assert np.abs(a - b).max() > 0.1
    # a point's value depends on the seed and the point only, not on the other points drawn
    np.testing.assert_array_equal(a[:100], sample_field(RandomField(0.2, LENGTH, 3), pts[:100]))


def test_bad_input_is_refused_naming_field_and_value():
    cases = [
        (dict(cov=-0.1), r"RandomField.cov must be >= 0 .*-0.1"),
        (dict(cov=float("nan")), r"RandomField.cov must be a finite number, got nan"),
        (dict(correlation_length=0.0), r"RandomField.correlation_length must be > 0 mm, got 0.0"),
        (dict(seed=-1), r"RandomField.seed must be an integer >= 0, got -1"),
        (dict(seed=1.5), r"RandomField.seed must be an integer >= 0, got 1.5"),
        (dict(marginal="beta"), r"RandomField.marginal must be one of lognormal, gaussian, weibull, got 'beta'"),
        (dict(model="spherical"), r"RandomField.model must be one of .*got 'spherical'"),
        (dict(cov=0.5, marginal="gaussian"), r"RandomField.cov must be <= 0.3333 for the gaussian marginal"),
    ]
    for change, message in cases:
        args = {"cov": 0.2, "correlation_length": 1.0, "seed": 1, **change}
        with pytest.raises(InputError, match=message):
            RandomField(**args)
    field = RandomField(0.2, 1.0, 1)
    with pytest.raises(InputError, match=r"points must be a numeric \(n, 2\) array"):
        sample_field(field, np.zeros((3, 3)))
    with pytest.raises(InputError, match="points must be finite"):
        sample_field(field, np.array([[0.0, np.nan]]))


def test_scene_parameters_are_checked():
    assert FIELD_MARGINALS == fields.MARGINALS and FIELD_MODELS == fields.MODELS
    with pytest.raises(InputError, match=r"parameter 'field_seed' applies to a random field only"):
        DirectTensionParams(field_seed=5)
    with pytest.raises(InputError, match=r"parameter 'strength_cov' .*<= 0.3333 for the gaussian marginal"):
        DirectTensionParams(strength_cov=0.5, field_marginal="gaussian")
    with pytest.raises(InputError, match=r"parameter 'strength_cov' must be >= 0"):
        DirectTensionParams(strength_cov=-0.2)
    with pytest.raises(InputError, match=r"parameter 'correlation_length' must be >= 0"):
        DirectTensionParams(strength_cov=0.2, correlation_length=-1.0)
    assert DirectTensionParams().random_field(2.0) is None
    assert DirectTensionParams(strength_cov=0.2).random_field(2.5).correlation_length == 2.5


def test_gauss_point_coordinates_agree_with_the_element_geometry():
    """The points lie where the element kernel puts them: node 1 + r1 e_x + ecc e_y."""
    lat = generate.voronoi_lattice(generate.rectangle(20.0, 10.0), 2.0, seed=2)
    for g in (1, 2, 3):
        xy = fields.gauss_point_coordinates(lat, g)
        geo = build_element_geometry(lat, g)
        start = lat.nodes[lat.elements[:, 0]]
        ex = np.c_[np.cos(geo.beta), np.sin(geo.beta)]
        ey = np.c_[-ex[:, 1], ex[:, 0]]
        rebuilt = start[:, None] + geo.r1[..., None] * ex[:, None] + geo.ecc[..., None] * ey[:, None]
        np.testing.assert_allclose(xy, rebuilt, atol=1e-9)
        drawn = fields.sample_at_gauss_points(RandomField(0.2, 3.0, 1), lat, g)
        assert drawn.shape == (lat.n_elements, g)


def test_per_element_strength_factor_unchanged_and_per_gauss_point_accepted():
    problem, _, weak = tension_problem(TensionParams(width=4.0, height=6.0, steps=2))
    m, g = problem.lattice.n_elements, problem.gauss_points
    f = problem.law.tensile_strength
    per_element = local_strength(problem, (m, g))
    np.testing.assert_array_equal(per_element, np.broadcast_to((f * np.where(weak, 0.95, 1.0))[:, None], (m, g)))
    repeated = dataclasses.replace(problem, strength_factor=np.repeat(problem.strength_factor[:, None], g, axis=1))
    np.testing.assert_array_equal(local_strength(repeated, (m, g)), per_element)
    assert check_element_size(repeated) == check_element_size(problem)
    # one strong Gauss point makes its element too long for the law
    strong = repeated.strength_factor.copy()
    strong[3, 1] = 100.0
    assert "elements 3" in check_element_size(dataclasses.replace(problem, strength_factor=strong))
    with pytest.raises(InputError, match=rf"strength_factor must have shape \({m},\) per element or \({m}, {g}\)"):
        dataclasses.replace(problem, strength_factor=np.ones((m, g + 1)))
    bad = np.ones((m, g))
    bad[5, 1] = -1.0
    with pytest.raises(InputError, match=r"strength_factor must be > 0 .*elements 5 have"):
        dataclasses.replace(problem, strength_factor=bad)
    assert isinstance(problem, FractureProblem)


def test_direct_tension_with_a_field_runs_and_records_it(tmp_path):
    from latticefrac.record.reader import _Entities, inspect_rrd, read_rrd
    from latticefrac.record.schema import ENTITY
    from latticefrac.record.writer import RerunRecorder

    scene = get("direct-tension")
    p = scene.params(
        width=20.0, height=20.0, min_distance=4.0, steps=6, final_displacement=0.01, strength_cov=0.2, field_seed=3
    )
    path = tmp_path / "field.rrd"
    result = scene.run(p, observers=[RerunRecorder(path)])
    problem = result.arrays["problem"]
    m, g = problem.lattice.n_elements, problem.gauss_points
    assert problem.strength_factor.shape == (m, g)
    block = result.summary["field"]
    lengths = np.linalg.norm(np.diff(problem.lattice.nodes[problem.lattice.elements], axis=1)[:, 0], axis=1)
    assert block["correlation_length"] == pytest.approx(lengths.mean())  # 0: the mean element length
    assert block["sample"] == fields.field_statistics(problem.strength_factor)
    assert block["field_seed"] == 3 and block["marginal"] == "lognormal" and block["gauss_points"] == m * g
    run = read_rrd(path)
    np.testing.assert_array_equal(run.strength_factor, problem.strength_factor)
    assert inspect_rrd(path)["strength_factor"] == block["sample"]
    assert ENTITY.strength_layer in _Entities(path).batches
    again = panel_problem(p)
    np.testing.assert_array_equal(again.strength_factor, problem.strength_factor)
    other = panel_problem(dataclasses.replace(p, field_seed=4))
    assert not np.array_equal(other.strength_factor, problem.strength_factor)
    uniform = dataclasses.replace(p, strength_cov=0.0, field_seed=1)
    assert panel_problem(uniform).strength_factor is None
    assert field_summary(uniform, problem.lattice) == {"strength_cov": 0.0, "toughness_cov": 0.0, "uniform": True}
    tough = dataclasses.replace(p, toughness_cov=0.3)
    path = tmp_path / "tough.rrd"
    problem = scene.run(tough, observers=[RerunRecorder(path)]).arrays["problem"]
    run = read_rrd(path)
    np.testing.assert_array_equal(run.toughness_factor, problem.toughness_factor)
    np.testing.assert_array_equal(run.strength_factor, problem.strength_factor)


# ---------------------------------------------------------------- G_f per Gauss point (toughness)
@pytest.mark.parametrize("name", ["exponential", "linear", "bilinear", "fib2010"])
def test_a_law_with_a_toughness_array_is_the_law_of_that_fracture_energy(name):
    from latticefrac.softening import make_law

    law, tough = make_law(name, 2.0, 0.01), make_law(name, 2.0, 0.025)
    w0 = np.full(50, 1e-4)
    w = w0 * np.geomspace(1.0, 500.0, 50)
    g = np.full(50, 0.025)
    np.testing.assert_allclose(law.envelope(w, w0, None, g), tough.envelope(w, w0), rtol=1e-14)
    np.testing.assert_allclose(law.work_to(w, w0, None, g), tough.work_to(w, w0), rtol=1e-14)
    np.testing.assert_allclose(law.dissipated(w, w0, None, g), tough.dissipated(w, w0), rtol=1e-14)
    np.testing.assert_allclose(law.separation_work(w0, None, g), tough.separation_work(w0), rtol=1e-14)
    np.testing.assert_array_equal(law.envelope(w, w0, None, None), law.envelope(w, w0))


@pytest.mark.parametrize("control", ["displacement", "events"])
def test_a_toughness_factor_of_two_equals_twice_the_fracture_energy(control):
    from latticefrac.fracture import execute

    p = TensionParams(steps=40, final_displacement=0.02)
    problem, _, _ = tension_problem(p)
    doubled, _, _ = tension_problem(dataclasses.replace(p, fracture_energy=2 * p.fracture_energy))
    factor = dataclasses.replace(problem, toughness_factor=np.full(problem.lattice.n_elements, 2.0))
    options = {"teeth": 20} if control == "events" else {}
    a, _, _ = execute(factor, "auto", control=control, control_options=options)
    b, _, _ = execute(doubled, "auto", control=control, control_options=options)
    assert len(a) == len(b) > 10
    np.testing.assert_allclose([s.load for s in a], [s.load for s in b], rtol=1e-9, atol=1e-12)
    assert a[-1].dissipated_energy == pytest.approx(b[-1].dissipated_energy, rel=1e-9)


def test_toughness_field_comes_from_the_strength_fields_draw_and_is_checked():
    p = DirectTensionParams(min_distance=6.0, strength_cov=0.2, toughness_cov=0.3, field_seed=4)
    problem = panel_problem(p)
    sf, tf = np.log(problem.strength_factor), np.log(problem.toughness_factor)
    assert np.corrcoef(sf.ravel(), tf.ravel())[0, 1] > 0.9999  # one Gaussian draw, two lognormal marginals
    assert tf.std() > sf.std()
    summary = field_summary(p, problem.lattice)
    assert summary["toughness_cov"] == 0.3 and summary["toughness_sample"]["mean"] == pytest.approx(1.0, abs=0.2)
    only = panel_problem(DirectTensionParams(min_distance=6.0, toughness_cov=0.2))
    assert only.strength_factor is None and only.toughness_factor.shape == (only.lattice.n_elements, 2)
    with pytest.raises(InputError, match="toughness_factor must be > 0"):
        dataclasses.replace(problem, toughness_factor=-problem.toughness_factor)
    with pytest.raises(InputError, match="applies to a random field only"):
        DirectTensionParams(field_seed=3)
