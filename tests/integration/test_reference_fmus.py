"""Conformance: the Modelica Reference FMUs as ``type = "fmu"`` scene parts.

Every model (BouncingBall, Dahlquist, Feedthrough, Stair, VanDerPol) x FMI 2.0/3.0 x model
exchange / co-simulation runs through a scene file (``cosim.run``) and is compared with
``fmpy.simulate_fmu`` on the same FMU and, where the model has one, with a closed form.

Tolerances:

* co-simulation against FMPy: the same ``doStep`` sequence on the same FMU, so equal to 1e-12;
* model exchange against FMPy: 5e-2 absolute.  That is FMPy's own error: measured here, its
  ``simulate_fmu`` ME result is 1e-3 off the free-fall closed form of BouncingBall at t = 0.2 s
  (before any event) and 0.037 off an accurate VanDerPol solution, whatever its
  ``relative_tolerance``; ours (``master.rtol = 1e-10``) is judged by the closed forms below;
* model exchange against closed forms: Dahlquist ``e^(-kt)`` to 1e-8; the bouncing ball's bounce
  times (free fall ``t1 = sqrt(2 h0 / g)``, then ``2 e^n v1 / g`` between bounces, ``v1 = sqrt(2
  g h0)``) to 1e-6 s and its apex heights ``e^(2n) h0`` to 1e-6 m; Stair ``1 + floor(t)`` exactly;
  VanDerPol against scipy's DOP853 at rtol 1e-12 to 1e-6;
* co-simulation against closed forms: the Reference FMUs' CS interface is forward Euler with a
  fixed internal step (Dahlquist 0.1 s: ``(1 - k 0.1)^n`` to 1e-12; VanDerPol 1e-2 s: Euler's
  recurrence to 1e-12; BouncingBall 1e-3 s: the first bounce time to 2 ms and the apex heights to
  1 cm, Euler's O(step) error; its bounce-time error grows bounce by bounce, 1.5 ms at the first
  and 34 ms at the eighth, measured here, so later bounce times are not compared).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

import cosim

DATA = Path(__file__).resolve().parents[1] / "data" / "reference-fmus"
MODELS = ("BouncingBall", "Dahlquist", "Feedthrough", "Stair", "VanDerPol")
VERSIONS = ("fmi2", "fmi3")
INTERFACES = ("model-exchange", "co-simulation")
RUN = {  # stop time [s], macro step [s]
    "BouncingBall": (3.0, 0.01),
    "Dahlquist": (5.0, 0.1),
    "Feedthrough": (1.0, 0.1),
    "Stair": (5.0, 0.2),
    "VanDerPol": (5.0, 0.01),
}
G, H0, E, V_MIN = 9.81, 1.0, 0.7, 0.1


def feedthrough_inputs(version: str) -> dict[str, float]:
    """Input values that exercise each type's conversion (0.1 is not a float32)."""
    out = {"Float64_continuous_input": 0.1, "Float64_discrete_input": -2.5, "Boolean_input": 1.0}
    out["Enumeration_input"] = 2.0
    if version == "fmi2":
        out["Int32_input"] = -7.0
    else:
        out |= {"Float32_continuous_input": 0.1, "Float32_discrete_input": 1e-3, "Int8_input": -7.0}
        out |= {"UInt8_input": 200.0, "Int16_input": -300.0, "UInt16_input": 60000.0, "Int32_input": -70000.0}
        out |= {"UInt32_input": 3e6, "Int64_input": -5e7, "UInt64_input": 9e7}  # below the blow-up limit
    return out


def scene_text(model: str, version: str, interface: str, fmu_rel: str) -> str:
    stop, step = RUN[model]
    lines = [
        "connections = []",
        "[scene]",
        f'name = "{model}_{version}"',
        f'description = "Reference FMU {model} ({version}, {interface})"',
        f'stop_time = {{ value = {stop}, unit = "s" }}',
        "[master]",
        'algorithm = "jacobi"',
        f'step = {{ value = {step}, unit = "s" }}',
        "rtol = 1e-10",
        f"[parts.{model.lower()}]",
        'type = "fmu"',
        f'path = "{fmu_rel}"',
        f'interface = "{interface}"',
    ]
    if model == "Feedthrough":
        ignore = ["String_input", "String_output"] + (
            ["Binary_input", "Binary_output"] if version == "fmi3" else []
        )
        lines.append("ignore = [" + ", ".join(f'"{n}"' for n in ignore) + "]")
        lines.append("[parts.feedthrough.inputs]")
        lines += [f"{k} = {v!r}" for k, v in feedthrough_inputs(version).items()]
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every model x version x interface through a scene file (run once, shared by the checks)."""
    tmp = tmp_path_factory.mktemp("reference-scenes")
    out = {}
    for model in MODELS:
        for version in VERSIONS:
            for interface in INTERFACES:
                fmu = DATA / version / f"{model}.fmu"
                path = tmp / f"{model}_{version}_{interface}.toml"
                path.write_text(scene_text(model, version, interface, os.path.relpath(fmu, tmp)))
                out[model, version, interface] = cosim.run(path)
    return out


def fmpy_result(model: str, version: str, interface: str) -> np.ndarray:
    stop, step = RUN[model]
    kind = "CoSimulation" if interface == "co-simulation" else "ModelExchange"
    starts = feedthrough_inputs(version) if model == "Feedthrough" else {}
    starts = {
        k: (bool(v) if k == "Boolean_input" else (int(v) if "Int" in k or "Enum" in k else v))
        for k, v in starts.items()
    }
    return simulate_fmu(
        str(DATA / version / f"{model}.fmu"),
        fmi_type=kind,
        stop_time=stop,
        output_interval=step,
        relative_tolerance=1e-6,
        start_values=starts,
    )


CASES = [(m, v, i) for m in MODELS for v in VERSIONS for i in INTERFACES]


@pytest.mark.parametrize(("model", "version", "interface"), CASES)
def test_every_reference_fmu_matches_fmpy_on_the_same_fmu(runs, model, version, interface):
    ds = runs[model, version, interface]
    assert ds.attrs["status"] == "ok", ds.attrs["message"]
    ref = fmpy_result(model, version, interface)
    part = model.lower()
    names = [n for n in ref.dtype.names if n != "time"]
    assert names, model
    tol = 1e-12 if interface == "co-simulation" else 5e-2
    for name in names:
        ours = ds[f"{part}__{name}"].values
        theirs = np.asarray(ref[name], dtype=float)
        t = np.asarray(ref["time"])
        # FMPy also records at events (before and after): take its last sample at each grid point
        ours_t = ds["time"].values
        idx = np.searchsorted(t, ours_t + 1e-9, side="right") - 1
        assert np.allclose(t[idx], ours_t, rtol=0, atol=1e-9), (model, name)
        theirs = theirs[idx]
        assert np.max(np.abs(ours - theirs)) <= tol * max(1.0, np.max(np.abs(theirs))), (model, name)


@pytest.mark.parametrize("version", VERSIONS)
def test_dahlquist_is_the_exponential_in_me_and_eulers_recurrence_in_cs(runs, version):
    t = runs["Dahlquist", version, "model-exchange"]["time"].values
    me = runs["Dahlquist", version, "model-exchange"]["dahlquist__x"].values
    np.testing.assert_allclose(me, np.exp(-t), rtol=0, atol=1e-8)
    cs = runs["Dahlquist", version, "co-simulation"]["dahlquist__x"].values
    n = np.rint(t / 0.1)
    np.testing.assert_allclose(cs, 0.9**n, rtol=1e-12, atol=0)


def bounce_times() -> np.ndarray:
    """The bouncing ball's bounces in free fall: t1 = sqrt(2 h0/g), then 2 e^n v1 / g apart,
    while the rebound speed e^n v1 stays above v_min."""
    v1 = math.sqrt(2 * G * H0)
    times = [math.sqrt(2 * H0 / G)]
    n = 1
    while E**n * v1 >= V_MIN:
        times.append(times[-1] + 2 * E**n * v1 / G)
        n += 1
    return np.array(times)


def last_bounce(t: np.ndarray, h: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """From samples in flight: the time of the bounce each one follows and the apex height after it."""
    tb = t + (v - np.sqrt(v**2 + 2 * G * h)) / G
    apex = h + v**2 / (2 * G)
    return tb, apex


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("interface", INTERFACES)
def test_bouncing_ball_bounces_when_and_as_high_as_free_fall_says(runs, version, interface):
    ds = runs["BouncingBall", version, interface]
    t, h, v = (ds[k].values for k in ("time", "bouncingball__h", "bouncingball__v"))
    assert h.min() >= 0.0  # never below the floor (ignoring events ends at h(3 s) = -43 m)
    expected = bounce_times()
    assert len(expected) == 11
    flying = (h > 1e-3) & (t > expected[0])
    tb, apex = last_bounce(t[flying], h[flying], v[flying])
    k = np.argmin(np.abs(tb[:, None] - expected[None, :]), axis=1)  # which bounce each sample follows
    tol_t, tol_h = (1e-6, 1e-6) if interface == "model-exchange" else (2e-3, 1e-2)
    timed = k >= 0 if interface == "model-exchange" else k == 0  # Euler's time error accumulates
    assert np.max(np.abs(tb - expected[k])[timed]) <= tol_t
    assert np.max(np.abs(apex - E ** (2 * (k + 1)) * H0)) <= tol_h
    if interface == "model-exchange":  # samples in flight after each of the first eight bounces
        assert set(range(8)) <= set(k)
    rest = expected[-1] + (0.02 if interface == "model-exchange" else 0.15)  # CS: Euler delays it 0.11 s
    assert np.all(np.abs(h[t > rest]) < 1e-12)  # at rest after the last bounce


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("interface", INTERFACES)
def test_stair_counts_the_time_events(runs, version, interface):
    ds = runs["Stair", version, interface]
    t = ds["time"].values
    np.testing.assert_array_equal(ds["stair__counter"].values, 1 + np.floor(t + 1e-9))


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("interface", INTERFACES)
def test_feedthrough_converts_every_port_type_as_stated(runs, version, interface):
    ds = runs["Feedthrough", version, interface]
    for name, value in feedthrough_inputs(version).items():
        out = ds[f"feedthrough__{name.replace('_input', '_output')}"].values
        if name.startswith("Float32"):
            expected = float(np.float32(value))  # rounded to the nearest float32
            assert expected != value
        else:
            expected = value
        np.testing.assert_array_equal(out, expected)


def van_der_pol(mu: float, x0: tuple[float, float], t: np.ndarray) -> np.ndarray:
    """x0' = x1, x1' = mu (1 - x0^2) x1 - x0 (the Reference FMU's equations), by scipy's DOP853."""
    from scipy.integrate import solve_ivp

    def f(_t: float, x: np.ndarray) -> list[float]:
        return [x[1], mu * (1 - x[0] ** 2) * x[1] - x[0]]

    sol = solve_ivp(f, (t[0], t[-1]), x0, method="DOP853", t_eval=t, rtol=1e-12, atol=1e-12)
    return sol.y.T


def van_der_pol_euler(mu: float, x0: tuple[float, float], n: int, dt: float) -> np.ndarray:
    """Forward Euler with step ``dt`` on the same equations (the FMUs' co-simulation solver)."""
    x = np.array(x0, dtype=float)
    out = [x.copy()]
    for _ in range(n):
        x = x + dt * np.array([x[1], mu * (1 - x[0] ** 2) * x[1] - x[0]])
        out.append(x.copy())
    return np.array(out)


@pytest.mark.parametrize("version", VERSIONS)
def test_van_der_pol_against_an_accurate_solution_and_eulers_recurrence(runs, version):
    me = runs["VanDerPol", version, "model-exchange"]
    t = me["time"].values
    ours = np.column_stack([me["vanderpol__x0"].values, me["vanderpol__x1"].values])
    np.testing.assert_allclose(ours, van_der_pol(1.0, (2.0, 0.0), t), rtol=0, atol=1e-6)
    cs = runs["VanDerPol", version, "co-simulation"]
    ours = np.column_stack([cs["vanderpol__x0"].values, cs["vanderpol__x1"].values])
    np.testing.assert_allclose(ours, van_der_pol_euler(1.0, (2.0, 0.0), len(t) - 1, 0.01), rtol=0, atol=1e-12)
