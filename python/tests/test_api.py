"""The Python API against the Rust code: the same numbers, clear errors, pickling, the
signals checked without a copy and kept as private copies, fit_many in parallel."""

import json
import pickle
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

import ltvid
from ltvid import _signal

OPTIONS = dict(band_hz=(0.01, 4.0), varying=("a0",), length_scale_s=80.0)


def test_fit_gives_the_rust_runs_numbers_to_the_bit(pendulum, tmp_path):
    """The record written exactly (repr) and run by the Rust pipeline as measured data,
    against ltvid.fit on the same arrays."""
    u, y, ts, _ = pendulum
    t = np.arange(len(u)) * ts
    with open(tmp_path / "record.csv", "w") as f:
        f.write("t,u,y\n")
        for row in zip(t, u, y):
            f.write(",".join(repr(float(v)) for v in row) + "\n")
    (tmp_path / "record.toml").write_text(
        textwrap.dedent(
            """
            name = "record"
            [data]
            csv = "record.csv"
            time = "t"
            input = "u"
            output = "y"
            [detrend]
            mode = "large_signal"
            [model]
            na = 2
            nb = 0
            varying = ["a0"]
            [estimator]
            band_hz = [0.01, 4.0]
            length_scale_s = 80.0
            [analysis]
            figures = false
            [output]
            dir = "out"
            """
        )
    )
    summary, _ = ltvid.run(tmp_path / "record.toml")
    ts_rust = (t[-1] - t[0]) / (len(t) - 1)
    estimate = ltvid.fit(u, y, ts_rust, **OPTIONS)
    for name in ("a1", "a2"):
        assert estimate.constants[name][0] == summary["coefficients"][name]["value"], name
        assert estimate.constants[name][1] == summary["coefficients"][name]["std"], name
    # a0's summary is over the output grid, not every sample: the constants, which depend
    # on the whole solve, are the check.


def test_the_pendulum_estimate_is_the_linearisation(pendulum):
    """a2 = m l^2 = 10, a1 = c l^2 = 1, a0(t) between -m g l and m g l."""
    u, y, ts, _ = pendulum
    estimate = ltvid.fit(u, y, ts, **OPTIONS)
    assert abs(estimate.constants["a2"][0] - 10.0) < 1e-3
    assert abs(estimate.constants["a1"][0] - 1.0) < 1e-2
    assert 95.0 < estimate.coefficients["a0"].max() < 99.0
    poles, std_re, _ = estimate.poles([100.0, 200.0])
    assert poles.shape == (2, 2) and std_re.shape == (2, 2)
    # Frozen poles of 10 s^2 + s + a0(t) at t = 200 s (time first): their product is a0 / 10.
    a0 = estimate.coefficients["a0"][int(200.0 / ts)]
    assert abs((poles[1, 0] * poles[1, 1]).real - a0 / 10.0) < 0.05 * abs(a0 / 10.0)
    three = estimate.poles([50.0, 100.0, 200.0])[0]
    assert three.shape == (3, 2) and np.array_equal(three[1:], poles)
    response, std_re, std_im = estimate.frozen_response([200.0], [0.1, 1.0])
    s = 2j * np.pi * np.array([0.1, 1.0])
    expected = 1.0 / (10.0 * s**2 + s + a0)
    assert np.allclose(response[0], expected, rtol=0.02)
    assert std_re.shape == std_im.shape == (1, 2)
    frame = pytest.importorskip("pandas") and estimate.to_pandas()
    assert list(frame.columns[:4]) == ["a0", "a1", "a2", "b0"]


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(y=np.zeros(5)), "lengths differ"),
        (dict(y="nan"), "non-finite value (NaN) at sample 7"),
        (dict(u=np.zeros((2, 3))), "one-dimensional"),
        (dict(u=["a", "b"]), "not an array of numbers"),
        (dict(u="complex"), "complex"),
        (dict(band_hz=(4.0, 0.01)), "lower edge must be below"),
        (dict(method="lsq"), "method must be one of 'gtls', 'ls', got 'lsq'"),
        (dict(varying=("a7",)), "unknown coefficient `a7`"),
        (dict(length_scale_s="long"), 'number or "auto"'),
        # Type mistakes name the argument and what it takes (issue 38, item 3).
        (dict(ts=np.arange(4.0)), "ts must be a real number, got an array of shape (4,)"),
        (dict(band_hz=4.0), "band_hz must be two numbers (f_min, f_max)"),
        (dict(na=2.7), "na must be a whole number (an int), got float 2.7"),
        (dict(nb=True), "nb must be a whole number"),
        (dict(iwls_iterations=-1), "iwls_iterations must be at least 0, got -1"),
        (dict(length_scale_s=-5.0), "length_scale_s must be a positive finite number"),
        (dict(smooth_term="yes"), "smooth_term must be True or False"),
        (dict(varying=3), "varying must be coefficient names"),
        (dict(weighting="sk"), "weighting must be one of 'auto', 'residual', 'output_error'"),
        (dict(noise_check=False), "noise_check must be a string"),
        (dict(tones_hz=0.3), "tones_hz must be frequencies in Hz"),
        (dict(tones_hz=(0.3, 9.0)), "must lie inside the band"),
    ],
)
def test_bad_input_is_named(pendulum, change, message):
    u, y, ts, _ = pendulum
    args = dict(u=u, y=y, **OPTIONS)
    args.update(change)
    if isinstance(args["y"], str):
        args["y"] = y.copy()
        args["y"][7] = np.nan
    if isinstance(args["u"], str):
        args["u"] = u.astype(complex)
    ts = args.pop("ts", ts)
    with pytest.raises(ltvid.LtvidError) as error:
        ltvid.fit(args.pop("u"), args.pop("y"), ts, **args)
    assert message in str(error.value)
    assert isinstance(error.value, ValueError)


def test_contiguous_float64_input_is_read_in_place(pendulum):
    u, _, _, _ = pendulum
    assert _signal("u", u) is u
    strided = np.repeat(u, 2)[::2]
    copied = _signal("u", strided)
    assert copied.flags.c_contiguous and np.array_equal(copied, strided)


def test_an_estimate_pickles_and_answers_the_same_after(pendulum):
    u, y, ts, _ = pendulum
    estimate = ltvid.fit(u, y, ts, **OPTIONS)
    back = pickle.loads(pickle.dumps(estimate))
    assert back._fitted is None
    for name in estimate.coefficients:
        assert np.array_equal(back.coefficients[name], estimate.coefficients[name])
        assert np.array_equal(back.std[name], estimate.std[name])
    assert back.constants == estimate.constants
    assert np.array_equal(back.poles([150.0])[0], estimate.poles([150.0])[0])


def test_fit_many_gives_the_serial_results_and_one_error_per_bad_record(pendulum):
    u, y, ts, _ = pendulum
    rng = np.random.default_rng(7)
    records = [(u, y + 1e-3 * rng.standard_normal(len(y)), ts) for _ in range(3)]
    bad = y.copy()
    bad[3] = np.inf
    records.insert(1, (u, bad, ts))
    results = ltvid.fit_many(records, **OPTIONS)
    assert isinstance(results[1], ltvid.LtvidError)
    assert "non-finite value (inf) at sample 3" in str(results[1])
    for record, result in zip(records, results):
        if isinstance(result, ltvid.LtvidError):
            continue
        serial = ltvid.fit(*record, **OPTIONS)
        assert result.constants == serial.constants
        assert np.array_equal(result.coefficients["a0"], serial.coefficients["a0"])
    with pytest.raises(ltvid.LtvidError, match="unknown options"):
        ltvid.fit_many(records, band_hz=(0.01, 4.0), lenght_scale_s=80.0)
    # A record that is not one, or 2-D, is its own error; "raise" names the first.
    odd = [records[0], (np.zeros((2, 5)), y, ts), "not a record", records[2]]
    mixed = ltvid.fit_many(odd, **OPTIONS)
    assert [type(r).__name__ for r in mixed] == ["Estimate", "LtvidError", "LtvidError", "Estimate"]
    assert "records[1] u must be one-dimensional" in str(mixed[1])
    assert mixed[3].constants == results[2].constants
    with pytest.raises(ltvid.LtvidError, match="record 1: records.1. u must be one-dimensional"):
        ltvid.fit_many(odd, errors="raise", **OPTIONS)
    with pytest.raises(ltvid.LtvidError, match="errors must be one of"):
        ltvid.fit_many(odd, errors="ignore", **OPTIONS)
    # An error pickles with its type and message (a process pool, a saved result list).
    back = pickle.loads(pickle.dumps(results))
    assert isinstance(back[1], ltvid.LtvidError)
    assert str(back[1]) == str(results[1])
    assert ltvid.LtvidError.__module__ == "ltvid"


def test_multisine_and_detrend():
    t, u = ltvid.multisine(100.0, (0.02, 4.0), 0.5, samples=4000, sample_rate_hz=20.0, lines=150)
    assert len(t) == len(u) == 4000
    assert abs(np.sqrt(np.mean(u**2)) - 0.5) < 1e-9
    # A trend in the basis (line, cos/sin(pi k t / T)) is recovered to rounding alone.
    trend = 0.3 + 0.01 * t + 0.2 * np.sin(2 * np.pi * t / 200.0)
    _, fitted, terms = ltvid.detrend(trend, 0.05, terms=4, lowest_excited_hz=0.02)
    assert terms == 4
    assert np.max(np.abs(fitted - trend)) < 1e-9
    # Under the multisine: BIC's K, and the two parts add up to the signal.
    detrended, fitted, terms = ltvid.detrend(u + trend, 0.05, lowest_excited_hz=0.02)
    assert 0 <= terms <= 10
    assert np.allclose(detrended + fitted, u + trend, rtol=0, atol=1e-12)
    with pytest.raises(ltvid.LtvidError, match="lowest"):
        ltvid.detrend(u, 0.05, terms=40, lowest_excited_hz=0.02)


def test_a_known_controller_makes_the_closed_loop_estimate_the_runs(tmp_path):
    """The noisy pendulum (20 dB sensor noise fed back through its digital PID): with the
    controller, ltvid.fit is the run's errors-in-variables estimate (to the CSV's 13
    digits); taken as open loop, a2 moves by more than a posterior std."""
    tomllib = pytest.importorskip("tomllib")
    from pathlib import Path

    config_path = Path(__file__).resolve().parents[2] / "configs" / "pendulum_noisy.toml"
    config = tomllib.loads(config_path.read_text())
    gains = config["simulate"]["controller"]
    summary, out = ltvid.run(config_path, out=tmp_path / "noisy")
    data = np.genfromtxt(Path(out) / "data.csv", delimiter=",", names=True)
    u, y, t = data["u"] - data["u_trend"], data["y"] - data["y_trend"], data["t"]
    ts = (t[-1] - t[0]) / (len(t) - 1)
    options = dict(OPTIONS, input_intersample="zoh")
    controller = {
        "kind": "digital_pid",
        "p": gains["p"],
        "i": gains["i"],
        "d": gains["d"],
        "derivative_filter_hz": gains["derivative_filter_hz"],
        "delay_samples": gains["delay_samples"],
    }
    closed = ltvid.fit(u, y, ts, controller=controller, **options)
    opened = ltvid.fit(u, y, ts, **options)
    run_a2 = summary["coefficients"]["a2"]
    assert abs(closed.constants["a2"][0] - run_a2["value"]) < 1e-3 * run_a2["std"]
    assert abs(opened.constants["a2"][0] - run_a2["value"]) > run_a2["std"]
    with pytest.raises(ltvid.LtvidError, match="controller"):
        ltvid.fit(u, y, ts, controller={"kind": "pid"}, **options)


def test_run_record_is_the_run_of_the_same_csv():
    """configs/example_csv.toml run on its CSV by ltvid.run, and its tables with the CSV's
    columns in memory by ltvid.run_record: the same summary (coefficients, fit, warnings)."""
    tomllib = pytest.importorskip("tomllib")
    import tempfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    path = root / "configs" / "example_csv.toml"
    tables = tomllib.loads(path.read_text())
    data = np.genfromtxt(root / "configs" / tables["data"]["csv"], delimiter=",", names=True)
    t = data["t"]
    ts = (t[-1] - t[0]) / (len(t) - 1)
    with tempfile.TemporaryDirectory() as directory:
        from_file, _ = ltvid.run(path, out=Path(directory) / "run")
    del tables["output"]
    tables["data"] = {}
    # The file schedules on its output column (so on the output's trend): no separate
    # scheduling signal here either.
    from_memory = ltvid.run_record(data["u"], data["y"], ts, tables)
    for key in ("coefficients", "fit", "warnings", "detrend_terms", "lpv"):
        assert from_memory[key] == from_file[key], key
    with pytest.raises(ltvid.LtvidError, match="scheduling"):
        ltvid.run_record(data["u"], data["y"], ts, dict(tables, data={"scheduling": "y"}))
    with pytest.raises(ltvid.LtvidError, match="unknown field `modle`"):
        ltvid.run_record(data["u"], data["y"], ts, dict(tables, modle={}))


def test_run_record_takes_two_scheduling_signals_as_the_csv_run_does(tmp_path):
    """A second scheduling column (docs/method.md "A second scheduling variable"): the
    example record with a slow column q beside it, run from a CSV by ltvid.run and from
    memory by ltvid.run_record(..., scheduling=(p, q)): the same LPV fits to the bit."""
    tomllib = pytest.importorskip("tomllib")
    root = Path(__file__).resolve().parents[2]
    text = (root / "configs" / "example_csv.toml").read_text()
    tables = tomllib.loads(text)
    data = np.genfromtxt(root / "configs" / tables["data"]["csv"], delimiter=",", names=True)
    t = data["t"]
    ts = (t[-1] - t[0]) / (len(t) - 1)
    q = 20.0 + 0.01 * t + 0.5 * np.sin(t / 30.0)
    csv = tmp_path / "two.csv"
    rows = ["t,u,y,p,q"] + [
        ",".join(repr(float(v)) for v in row) for row in zip(t, data["u"], data["y"], data["y"], q)
    ]
    csv.write_text("\n".join(rows) + "\n")
    experiment = tmp_path / "two.toml"
    experiment.write_text(
        text.replace('csv = "data/example.csv"', f'csv = "{csv}"').replace(
            'scheduling = "y"', 'scheduling = ["p", "q"]'
        )
    )
    from_file, _ = ltvid.run(experiment, out=tmp_path / "run")
    del tables["output"]
    tables["data"] = {}
    from_memory = ltvid.run_record(data["u"], data["y"], ts, tables, scheduling=(data["y"], q))
    for key in ("coefficients", "lpv", "warnings"):
        assert from_memory[key] == from_file[key], key
    model = json.loads((tmp_path / "run" / "lpv.json").read_text())
    assert model["second_scheduling"]["scheduling"] == "column q"


def test_fit_warns_and_refuses_an_input_without_power(pendulum):
    import warnings

    u, y, ts, _ = pendulum
    # A length scale the coefficients can follow the excitation with: an LtvidWarning, and
    # the same in estimate.warnings; as an error under simplefilter("error").
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        estimate = ltvid.fit(u, y, ts, **{**OPTIONS, "length_scale_s": 5.0})
    codes = [code for code, _ in estimate.warnings]
    assert "length_scale_short" in codes, codes
    assert any(issubclass(w.category, ltvid.LtvidWarning) and "length_scale_short" in str(w.message) for w in caught)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ltvid.LtvidWarning)
        with pytest.raises(ltvid.LtvidWarning):
            ltvid.fit(u, y, ts, **{**OPTIONS, "length_scale_s": 5.0})
    # The clean fit warns of nothing.
    with warnings.catch_warnings():
        warnings.simplefilter("error", ltvid.LtvidWarning)
        assert ltvid.fit(u, y, ts, **OPTIONS).warnings == []
    # A zero input is an error naming the band.
    with pytest.raises(ltvid.LtvidError, match="no power in the band"):
        ltvid.fit(np.zeros_like(u), y, ts, **OPTIONS)


def test_the_estimate_keeps_its_own_record_and_answers_inside_it_only(pendulum):
    """Issue 38, items 6 and 10: the caller's arrays changed after the fit change nothing
    (the pickled estimate refits its own copy to the same numbers); the returned arrays are
    read-only; a time outside the record is refused by name."""
    u, y, ts, _ = pendulum
    mine = u.copy()
    estimate = ltvid.fit(mine, y, ts, **OPTIONS)
    a0 = estimate.coefficients["a0"].copy()
    poles = estimate.poles(50.0)[0].copy()
    mine[:] = 0.0
    back = pickle.loads(pickle.dumps(estimate))
    assert np.array_equal(back.coefficients["a0"], a0)
    assert np.array_equal(back.poles(50.0)[0], poles)
    with pytest.raises(ValueError):
        estimate.coefficients["a0"][0] = 1.0
    duration = len(estimate.t) * ts
    for t in (-5.0, duration + 1.0, 1e6, float("nan")):
        with pytest.raises(ltvid.LtvidError, match="outside the record"):
            estimate.poles(t)
    with pytest.raises(ltvid.LtvidError, match="outside the record"):
        estimate.frozen_response([10.0, 1e6], [1.0])


def test_weighting_and_noise_check_are_the_estimator_keys(pendulum):
    """Issue 38, item 2: the [estimator] keys weighting and noise_check reach fit: "auto"
    is "residual" for nb = 0 (the same numbers), "output_error" another estimate, and the
    noise check off is taken."""
    u, y, ts, _ = pendulum
    auto = ltvid.fit(u, y, ts, **OPTIONS)
    residual = ltvid.fit(u, y, ts, weighting="residual", **OPTIONS)
    assert residual.constants == auto.constants
    with warnings.catch_warnings():
        # Output-error weights on this nb = 0 record: its residual test reads 3.37 > 3.15.
        warnings.simplefilter("ignore", ltvid.LtvidWarning)
        output_error = ltvid.fit(u, y, ts, weighting="output_error", **OPTIONS)
    assert output_error.constants != auto.constants
    assert output_error.options["weighting"] == "output_error"
    off = ltvid.fit(u, y, ts, noise_check="off", **OPTIONS)
    assert off.options["noise_check"] == "off"


def test_a_given_output_tone_is_fitted_beside_the_model(pendulum):
    """tones_hz reaches the estimator: an output tone between the record's bins biases the
    constants when left out, and fitted beside the model leaves them near the clean
    record's."""
    u, y, ts, _ = pendulum
    t = np.arange(len(u)) * ts
    # Measured: a1 0.99969 clean, 0.98866 with the tone left out, 0.99989 fitted beside.
    hz = 1.2345
    y_tone = y + 0.05 * np.sin(2 * np.pi * hz * t + 0.4)
    clean = ltvid.fit(u, y, ts, **OPTIONS).constants["a1"][0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ltvid.LtvidWarning)
        without = ltvid.fit(u, y_tone, ts, **OPTIONS).constants["a1"][0]
        fitted = ltvid.fit(u, y_tone, ts, tones_hz=[hz], **OPTIONS)
    with_tone = fitted.constants["a1"][0]
    assert fitted.options["tones_hz"] == [hz]
    assert abs(with_tone - clean) < 0.2 * abs(without - clean), (clean, without, with_tone)


def test_varying_all_is_every_coefficient_but_the_fixed_one(pendulum):
    """Issue 38, item 2: varying="all" means what the experiment key means; "search" is
    refused with the way to a search."""
    u, y, ts, _ = pendulum
    options = dict(OPTIONS, varying="all", na=2, nb=0)
    estimate = ltvid.fit(u, y, ts, **options)
    assert estimate.options["varying"] == ["a0", "a1", "a2"]
    with pytest.raises(ltvid.LtvidError, match="run_record"):
        ltvid.fit(u, y, ts, **dict(OPTIONS, varying="search"))


def test_every_option_of_fit_is_documented_and_the_repr_is_short(pendulum):
    """Issue 38, item 6: help(ltvid.fit) has a Parameters section naming every argument,
    and an Estimate's repr rounds its constants."""
    import inspect

    doc = ltvid.fit.__doc__
    section = doc[doc.index("Parameters\n") : doc.index("Returns\n")]
    for name in inspect.signature(ltvid.fit).parameters:
        assert name in section, name
    u, y, ts, _ = pendulum
    text = repr(ltvid.fit(u, y, ts, **OPTIONS))
    assert "a2=" in text and "±" in text and len(text) < 200, text


def test_fits_options_are_the_documented_keys_and_the_search_runs_from_python(pendulum):
    """Issue 38, item 2: every keyword option of fit is a key of docs/experiment.md's
    [model] or [estimator] table (one set of names); a controller takes either spelling of
    its gains; order lists are the structure search, named, and run_record runs it."""
    import inspect
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    docs = (root / "docs" / "experiment.md").read_text()

    def keys(section):
        start = docs.index(f"## `[{section}]`")
        end = docs.index("\n## ", start + 1)
        rows = [line for line in docs[start:end].splitlines() if line.startswith("| `")]
        return {name for row in rows for name in re.findall(r"`([a-z_0-9]+)`", row.split("|")[1])}

    documented = keys("model") | keys("estimator")
    own = {"u", "y", "ts", "controller"}  # the record, and [data] controller
    for name in inspect.signature(ltvid.fit).parameters:
        if name not in own:
            assert name in documented, name
    assert "controller" in keys("data")
    u, y, ts, _ = pendulum
    with pytest.raises(ltvid.LtvidError, match="structure search.*run_record"):
        ltvid.fit(u, y, ts, **dict(OPTIONS, na=[1, 2]))
    # The search from Python: run_record with an order list ranks both candidates.
    tables = {
        "model": {"na": [1, 2], "nb": 0, "varying": ["a0"]},
        "estimator": {"band_hz": list(OPTIONS["band_hz"]), "length_scale_s": 80.0},
        "detrend": {"terms": 4},
        "analysis": {"figures": False},
    }
    summary = ltvid.run_record(u, y, ts, tables)
    assert len(summary["structure_search"]["candidates"]) == 2


def test_the_stubs_match_the_compiled_module_and_every_function_has_numpydoc():
    """Issue 38, item 6: _ltvid.pyi names every compiled function with the compiled
    signature's parameters, its _Options the keys ltvid._options gives; every public
    function and Estimate method documents each parameter (numpydoc Parameters/Returns)."""
    import ast
    import inspect
    from pathlib import Path

    from ltvid import _ltvid

    tree = ast.parse((Path(ltvid.__file__).parent / "_ltvid.pyi").read_text())
    functions = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    for name, node in functions.items():
        compiled = getattr(_ltvid, name)
        stub = [a.arg for a in node.args.args]
        actual = list(inspect.signature(compiled).parameters)
        assert stub == actual, (name, stub, actual)
    classes = {n.name: n for n in tree.body if isinstance(n, ast.ClassDef)}
    fitted = {n.name for n in classes["Fitted"].body if isinstance(n, ast.FunctionDef)}
    assert fitted == {n for n in dir(_ltvid.Fitted) if not n.startswith("_")}
    keys = {n.target.id for n in classes["_Options"].body if isinstance(n, ast.AnnAssign)}
    assert keys == set(ltvid._options((0.1, 1.0), 2, 0, ("a0",), None, "auto", "auto",
                                      "gtls", "band_limited", 10, None, True))
    public = [ltvid.fit, ltvid.fit_many, ltvid.multisine, ltvid.detrend, ltvid.run,
              ltvid.run_record, ltvid.Estimate.poles, ltvid.Estimate.frozen_response]
    for function in public:
        doc = function.__doc__
        assert "Parameters\n" in doc and "Returns\n" in doc, function.__name__
        section = doc[doc.index("Parameters\n"): doc.index("Returns\n")]
        for name in inspect.signature(function).parameters:
            if name not in ("self", "options"):
                assert name in section, (function.__name__, name)


def test_run_record_names_the_dict_key_of_a_bad_value():
    """Issue 38, item 9: run_record's errors name the key path in the user's dict, not a
    line of a TOML text the user never wrote."""
    u = np.random.default_rng(1).normal(size=2000)
    y = np.convolve(u, [0.5, 0.3], "same")
    with pytest.raises(ltvid.LtvidError) as caught:
        ltvid.run_record(u, y, 0.01, {"model": {"na": 2.5}, "estimator": {"band_hz": [0.1, 10.0]}})
    message = str(caught.value)
    assert 'experiment["model"]["na"]' in message and "line" not in message, message
    assert "whole number" in message, message


def test_an_error_and_an_estimate_unpickle_in_another_process(pendulum):
    """Issue 38, item 4: an LtvidError and an Estimate pickled here load in a fresh Python
    process (what a process pool does with a result) with their message and numbers."""
    import subprocess
    import sys

    u, y, ts, _ = pendulum
    estimate = ltvid.fit(u, y, ts, **OPTIONS)
    error = ltvid.fit_many([(u, y[:-1], ts)], **OPTIONS)[0]
    assert isinstance(error, ltvid.LtvidError)
    payload = pickle.dumps((estimate, error))
    script = (
        "import pickle, sys, ltvid\n"
        "estimate, error = pickle.loads(sys.stdin.buffer.read())\n"
        "assert isinstance(error, ltvid.LtvidError)\n"
        "print(repr(estimate.constants['a2'][0]))\n"
        "print(error)\n"
    )
    done = subprocess.run([sys.executable, "-c", script], input=payload, capture_output=True, check=True)
    value, message = done.stdout.decode().splitlines()[:2]
    assert float(value) == estimate.constants["a2"][0]
    assert message == str(error) and message


def test_a_missing_file_is_file_not_found_and_a_fit_releases_the_gil(pendulum, tmp_path):
    """Issue 38, item 10: a missing experiment file is FileNotFoundError (an OSError); while
    a fit runs in Rust, another Python thread progresses (the GIL is released)."""
    import threading

    with pytest.raises(FileNotFoundError):
        ltvid.run(tmp_path / "no-such.toml")
    u, y, ts, _ = pendulum
    count = [0]
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            count[0] += 1

    thread = threading.Thread(target=spin)
    thread.start()
    try:
        before = count[0]
        ltvid.fit_many([(u, y, ts)] * 4, **OPTIONS)
        during = count[0] - before
    finally:
        stop.set()
        thread.join()
    # Holding the GIL for the whole call, the spinning thread would count a handful.
    assert during > 10_000, during


def test_run_of_several_records_makes_one_model(tmp_path):
    """Issue 36, item 4, from Python: an experiment whose csv lists two records runs each
    beside the output directory and returns the pooled summary."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    lines = (root / "configs" / "data" / "example.csv").read_text().splitlines()
    half = (len(lines) - 1) // 2
    (tmp_path / "first.csv").write_text("\n".join([lines[0]] + lines[1 : 1 + half]))
    (tmp_path / "second.csv").write_text("\n".join([lines[0]] + lines[1 + half :]))
    (tmp_path / "both.toml").write_text(
        'name = "both"\n[data]\ncsv = ["first.csv", "second.csv"]\n[model]\nna = 2\n'
        'varying = ["a0"]\n[estimator]\nband_hz = [0.02, 4.0]\nlength_scale_s = 40.0\n'
        '[analysis]\nfigures = false\nscheduling_kind = "angle"\n'
    )
    summary, directory = ltvid.run(tmp_path / "both.toml", out=tmp_path / "out" / "both")
    assert [r["name"] for r in summary["records"]] == ["both_first", "both_second"]
    assert (tmp_path / "out" / "both_first" / "summary.json").is_file()
    assert Path(directory, "lpv.json").is_file()
