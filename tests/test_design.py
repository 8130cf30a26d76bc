"""Parameter objects: validation that names the parameter, x64 policy, pytrees."""

import os
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj

GOOD = dict(m=2.0, A=4e-3, C=3e-3, z_M=2.5e-5, H0=2.5)


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("m", -1.0, "`m` must be finite and > 0 kg"),
        ("m", 0.0, "`m` must be finite and > 0 kg"),
        ("m", float("nan"), "`m`"),
        ("A", 0.0, "`A` must be finite and > 0 kg m^2"),
        ("A", -4e-3, "`A`"),
        ("C", -1e-3, "`C` must be finite and in [0, 2 A - 2 m z_M^2] kg m^2"),
        ("C", 9e-3, "`C` must be finite and in [0, 2 A - 2 m z_M^2] kg m^2"),
        ("C", float("nan"), "`C`"),
        ("z_M", float("inf"), "`z_M` must be finite"),
        ("H0", float("nan"), "`H0` must be finite"),
        ("m", [1.0, 2.0], "`m` must be a scalar"),
        ("A", "heavy", "`A` must be a real number"),
    ],
)
def test_design_rejects_bad_input(field, value, words):
    with pytest.raises(ValueError) as err:
        sj.GyroPendulum(**{**GOOD, field: value})
    assert words in str(err.value)


@pytest.mark.parametrize(
    "field, value",
    [("R", -1.0), ("R", 0.0), ("g", 0.0), ("g", float("nan")), ("Omega", float("inf"))],
)
def test_earth_rejects_bad_input(field, value):
    with pytest.raises(ValueError, match=f"`{field}` must be finite"):
        sj.Earth(**{field: value})


def test_bad_input_under_jit_raises():
    make = jax.jit(lambda m: sj.GyroPendulum(**{**GOOD, "m": m}).m)
    assert float(make(3.0)) == 3.0
    with pytest.raises(Exception, match="`m` must be finite and > 0 kg"):
        make(-3.0).block_until_ready()


def test_fields_are_float64_arrays_and_module_is_immutable():
    d = sj.GyroPendulum(m=2, A=1, C=1, z_M=0, H0=0)  # ints are converted
    for leaf in jax.tree_util.tree_leaves(d):
        assert leaf.dtype == jnp.float64 and leaf.shape == ()
    with pytest.raises(AttributeError):
        d.m = 3.0
    assert eqx.tree_equal(d.replace(m=2.0), d)


def test_from_rotor():
    d = sj.GyroPendulum.from_rotor(
        rotor_mass=1.5,
        rotor_A=2e-3,
        rotor_C=1e-3,
        spin=2500.0,
        housing_mass=0.5,
        housing_A=2e-3,
        housing_C=5e-4,
        z_M=1e-5,
    )
    assert float(d.m) == 2.0 and float(d.A) == 4e-3
    assert float(d.C) == pytest.approx(1.5e-3, rel=1e-15)
    assert float(d.H0) == pytest.approx(2.5, rel=1e-15)
    with pytest.raises(ValueError, match="`rotor_C`"):
        sj.GyroPendulum.from_rotor(rotor_mass=1.0, rotor_A=1.0, rotor_C=0.0, spin=1.0)
    with pytest.raises(ValueError, match="`housing_mass`"):
        sj.GyroPendulum.from_rotor(
            rotor_mass=1.0, rotor_A=1.0, rotor_C=1.0, spin=1.0, housing_mass=-1.0
        )


def test_earth_defaults_reproduce_magnus():
    e = sj.Earth()
    assert float(e.orbital_speed) == pytest.approx(7905.66, abs=0.01)
    assert float(e.schuler_period) == pytest.approx(5063.48, abs=0.01)


def test_float32_mode_is_refused_with_instructions():
    code = (
        "import schuler_jax as sj\n"
        "try:\n"
        "    sj.GyroPendulum(m=1.0, A=1.0, C=1.0)\n"
        "except sj.Float64RequiredError as e:\n"
        "    print('REFUSED', e)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout
    assert out.startswith("REFUSED")
    assert "jax_enable_x64" in out


# --- constraints: stated once, read by the study ---------------------------

# (class, field) -> a call building the class with the field at a value (by
# default an allowed one): the constraints of the class must allow exactly
# what its constructor allows.
_BUILD = {
    ("GyroPendulum", "m"): lambda v: sj.GyroPendulum(**{**GOOD, "m": v}),
    ("GyroPendulum", "A"): lambda v: sj.GyroPendulum(**{**GOOD, "A": v}),
    ("GyroPendulum", "C"): lambda v=1e-3: sj.GyroPendulum(**{**GOOD, "C": v}),
    ("Earth", "R"): lambda v: sj.Earth(R=v),
    ("Earth", "g"): lambda v: sj.Earth(g=v),
    ("AtRest", "lat_deg"): lambda v: sj.AtRest(v),
    ("Course", "speed"): lambda v: sj.Course(45.0, speed=v),
    ("GreatCircleCourse", "lat_deg"): lambda v: sj.GreatCircleCourse(v),
    ("Turn", "rate"): lambda v: sj.Turn(0.0, 90.0, rate=v),
    ("SpeedChange", "duration"): lambda v: sj.SpeedChange(0.0, 1.0, v),
    ("LogNormalBand", "width"): lambda v: sj.LogNormalBand(0.1, 10.0, width=v),
    ("WaveBand", "gamma"): lambda v: sj.WaveBand(0.1, gamma=v),
    ("WaveBand", "asymmetry"): lambda v: sj.WaveBand(0.1, asymmetry=v),
    ("Roll", "period"): lambda v: sj.Roll(1.0, v),
    ("Heave", "amplitude"): lambda v: sj.Heave(v, 5.0),
}


@pytest.mark.parametrize(
    "cls_name, field", list(_BUILD), ids=[".".join(k) for k in _BUILD]
)
def test_constraints_allow_what_the_constructor_allows(cls_name, field):
    build = _BUILD[(cls_name, field)]
    cs = sj.constraints_of(getattr(sj, cls_name))
    c = cs[field]
    obj = build() if field == "C" else build(1.0)
    ends = [x for x in (c.low, c.high) if isinstance(x, float) and np.isfinite(x)]
    if isinstance(c.high, str):  # C in [0, 2 A]
        ends.append(float(c.bounds(obj)[1]))
    assert ends, c
    for end in ends:
        for v in (end - 1e-9 * max(1.0, abs(end)), end, end + 1e-9 * max(1, abs(end))):
            change = {field: np.float64(v)}
            allowed = all(bool(jnp.all(o.holds(obj, change))) for o in cs.values())
            try:
                build(v)
                built = True
            except ValueError:
                built = False
            assert allowed == built, (c, v)
    assert not bool(cs[field].holds(obj, {field: np.float64(np.nan)}))


def test_constraints_of_reads_the_class_attribute():
    class Rod(eqx.Module):
        L: jax.Array
        k: jax.Array
        __constraints__ = {
            "L": ("m", "(0, 10]", "length"),
            "k": ("N/m", "[0.5 L, inf)", "stiffness, at least half the length"),
        }

    rod = Rod(jnp.asarray(2.0), jnp.asarray(1.5))
    cs = sj.constraints_of(rod)
    assert cs == sj.constraints_of(Rod)
    L, k = cs["L"], cs["k"]
    assert isinstance(L, sj.Constraint)
    assert (L.unit, L.low, L.high, L.low_inclusive, L.high_inclusive) == (
        "m",
        0.0,
        10.0,
        False,
        True,
    )
    assert L.range == "(0, 10] m" and k.interval == "[0.5 L, inf)"
    assert [float(b) for b in k.bounds(rod)] == [1.0, np.inf]
    assert bool(k.holds(rod)) and not bool(k.holds(rod, {"L": np.float64(4.0)}))
    assert sj.constraints_of(sj.GyroPendulum(**GOOD))["H0"].unit == "kg m^2/s"

    class Bad(eqx.Module):
        x: jax.Array
        __constraints__ = {"x": ("m", "0 < x < 1", "")}

    with pytest.raises(ValueError, match=r"`Bad.__constraints__\['x'\]`"):
        sj.constraints_of(Bad)


# --- the torques of real instruments (physics.md 1b) -----------------------


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("damping", -1e-3, "`damping` must be finite and >= 0 N m s"),
        ("damping", float("inf"), "`damping` must be finite"),
        ("erection", -1.0, "`erection` must be finite and >= 0 N m/rad"),
        ("erection", float("nan"), "`erection`"),
        ("erection_limit", 0.0, "`erection_limit` must be finite and > 0 rad, or inf"),
        ("erection_limit", float("nan"), "`erection_limit`"),
        ("velocity_correction", 2.5, "`velocity_correction` must be finite and in [0, 2]"),
        ("velocity_correction", -0.1, "`velocity_correction`"),
        ("damping", [1.0, 2.0], "`damping` must be a scalar"),
    ],
)  # fmt: skip
def test_torques_reject_bad_input(field, value, words):
    with pytest.raises(ValueError) as err:
        sj.GyroPendulum(**GOOD, **{field: value})
    assert words in str(err.value)


def test_torques_default_to_zero_are_float64_and_travel_with_the_design():
    d = sj.GyroPendulum(**GOOD)
    assert float(d.damping) == float(d.erection) == float(d.velocity_correction) == 0
    assert float(d.erection_limit) == float("inf") and bool(d.undamped)
    t = d.replace(damping=1e-3, erection=2e-3, erection_limit=0.01)
    t = t.replace(velocity_correction=1.0)
    assert float(t.damping) == 1e-3 and float(t.erection_limit) == 0.01
    assert not bool(t.undamped)
    for leaf in jax.tree_util.tree_leaves(t):
        assert leaf.dtype == jnp.float64 and leaf.shape == ()
    r = sj.GyroPendulum.from_rotor(
        rotor_mass=1.0, rotor_A=1.0, rotor_C=1.0, spin=1.0, damping=0.5
    )
    assert float(r.damping) == 0.5
    with pytest.raises(ValueError, match="not fields of GyroPendulum"):
        d.replace(dampng=1.0)
    # vmappable and differentiable like every other field; checked under jit.
    batch = jax.vmap(lambda c: sj.GyroPendulum(**GOOD, damping=c))(
        jnp.array([0.0, 1.0])
    )
    assert batch.damping.shape == (2,) and batch.erection.shape == (2,)
    g = jax.grad(lambda c: sj.modes(d.replace(damping=c)).root_nutation.imag)(1e-3)
    assert float(g) > 0
    make = jax.jit(
        lambda s: sj.GyroPendulum(**GOOD, velocity_correction=s).velocity_correction
    )
    with pytest.raises(Exception, match="`velocity_correction` must be finite"):
        make(3.0).block_until_ready()
