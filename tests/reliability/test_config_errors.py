"""Every way a controller configuration can be wrong gets a one-line error naming the key:
from `modelfree check`, from `modelfree package` (which then writes no FMU), and from
fmi2Instantiate when the bad configuration was put into an FMU by hand (resources/config.toml
of an unpacked FMU edited, the original GUID passed: validation comes before the GUID check,
so the validation error is what the host sees).

Each case edits examples/linear2x2.toml and names the key the message must quote (as
``configuration key `KEY` ...``)."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
import zipfile

import pytest

from fmi2_ctypes import Host, model_description  # noqa: E402
from modelfree_build import EXAMPLES, cli, controller_fmu  # noqa: E402

BASE = (EXAMPLES / "linear2x2.toml").read_text()


def sub(old: str, new: str, count: int = 1):
    """An edit replacing the first `count` occurrences of `old` (which must be there)."""

    def f(text: str) -> str:
        assert old in text, old
        return text.replace(old, new, count)

    return f


def drop_line(prefix: str):
    def f(text: str) -> str:
        lines = text.splitlines(keepends=True)
        for i, line in enumerate(lines):
            if line.startswith(prefix):
                del lines[i]
                return "".join(lines)
        raise AssertionError(prefix)

    return f


def drop_tables(header: str):
    """Remove every [[header]] table and its sub-tables ([header.x])."""

    def f(text: str) -> str:
        out, skipping = [], False
        for line in text.splitlines(keepends=True):
            if line.startswith("["):
                name = line.strip().strip("[]")
                skipping = name == header or name.startswith(header + ".")
            if not skipping:
                out.append(line)
        return "".join(out)

    return f


def channel_not_array(text: str) -> str:
    return sub('reference = "generator"', 'reference = "generator"\nchannel = 3')(drop_tables("channel")(text))


def drop_estimator_table(text: str) -> str:
    return text.replace("[channel.estimator]\nwindow = 0.1\n", "", 1)


def channels(n: int):
    """n channels and n inputs, alpha n x n diagonal."""

    def f(text: str) -> str:
        head = text.split("[[channel]]")[0]
        rows = ", ".join("[" + ", ".join("10.0" if i == j else "0.0" for i in range(n)) + "]" for j in range(n))
        head = re.sub(r"alpha = .*\n", f"alpha = [{rows}]\n", head)
        ch = "".join(f'\n[[channel]]\nname = "y{j}"\norder = 1\nKp = 2.0\n[channel.estimator]\nwindow = 0.1\n' for j in range(n))
        inp = "".join(f'\n[[input]]\nname = "u{j}"\n' for j in range(n))
        return head + ch + inp

    return f


def three_channels_two_inputs(text: str) -> str:
    t = channels(3)(text)
    return t[: t.rindex("[[input]]")]


# (id, edit, key the error must name)
CASES = [
    # missing keys
    ("missing-name", drop_line("name = \"linear2x2_ipid\""), "name"),
    ("missing-sample_period", drop_line("sample_period"), "sample_period"),
    ("missing-alpha", drop_line("alpha"), "alpha"),
    ("missing-channels", drop_tables("channel"), "channel"),
    ("missing-inputs", drop_tables("input"), "input"),
    ("missing-estimator", drop_estimator_table, "channel[1].estimator"),
    ("missing-window", sub("[channel.estimator]\nwindow = 0.1\n", "[channel.estimator]\nkappa = 1.0\n"), "channel[1].estimator.window"),
    ("empty-file", lambda t: "", "name"),
    # wrong types
    ("type-sample_period", sub("sample_period = 0.01", 'sample_period = "fast"'), "sample_period"),
    ("type-alpha-scalar", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = 10.0"), "alpha"),
    ("type-alpha-entry", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", 'alpha = [[10.0, "x"], [0.0, 10.0]]'), "alpha"),
    ("type-order-float", sub("order = 1\n", "order = 1.5\n"), "channel[1].order"),
    ("type-Kp-string", sub("Kp = 2.0", 'Kp = "high"'), "channel[1].Kp"),
    ("type-bad_sample_limit-negative", sub('reference = "generator"', 'reference = "generator"\nbad_sample_limit = -1'), "bad_sample_limit"),
    ("type-u_applied-string", sub('reference = "generator"', 'reference = "generator"\nu_applied = "yes"'), "u_applied"),
    ("type-window-bool", sub("window = 0.1", "window = true"), "channel[1].estimator.window"),
    ("type-channel-not-array", channel_not_array, "channel"),
    # out of range
    ("range-sample_period-negative", sub("sample_period = 0.01", "sample_period = -0.01"), "sample_period"),
    ("range-sample_period-inf", sub("sample_period = 0.01", "sample_period = inf"), "sample_period"),
    ("range-sample_period-zero-no-nominal", sub("sample_period = 0.01", "sample_period = 0.0"), "nominal_step"),
    ("range-nominal_step-negative", sub("sample_period = 0.01", "sample_period = 0.0\nnominal_step = -0.01"), "nominal_step"),
    ("range-order-3", sub("order = 1\n", "order = 3\n"), "channel[1].order"),
    ("range-window-below-Ts", sub("window = 0.1", "window = 0.001"), "channel[1].estimator.window"),
    ("range-window-huge", sub("window = 0.1", "window = 1e12"), "channel[1].estimator.window"),
    ("range-window-nan", sub("window = 0.1", "window = nan"), "channel[1].estimator.window"),
    ("range-kappa", sub("window = 0.08", "window = 0.08\nkappa = 0.5"), "channel[2].estimator.kappa"),
    ("range-mu", sub("window = 0.08", "window = 0.08\nmu = 60.0"), "channel[2].estimator.mu"),
    ("range-N", sub("window = 0.1", "window = 0.1\nN = 20"), "channel[1].estimator.N"),
    ("range-theta-number", sub("window = 0.1", "window = 0.1\ntheta = 2.0"), "channel[1].estimator.theta"),
    ("range-theta-name", sub("window = 0.1", 'window = 0.1\ntheta = "sideways"'), "channel[1].estimator.theta"),
    ("range-rule", sub("window = 0.1", 'window = 0.1\nrule = "simpson3"'), "channel[1].estimator.rule"),
    ("range-transition_time", sub("transition_time = 2.0", "transition_time = 0.0"), "channel[1].transition_time"),
    ("range-tracking_time", sub("transition_time = 2.0", "transition_time = 2.0\ntracking_time = -1.0"), "channel[1].tracking_time"),
    ("range-tune_deviation_limit-negative", sub("transition_time = 2.0", "transition_time = 2.0\ntune_deviation_limit = -1.0"), "channel[1].tune_deviation_limit"),
    ("range-tune_deviation_limit-zero", sub("transition_time = 2.0", "transition_time = 2.0\ntune_deviation_limit = 0.0"), "channel[1].tune_deviation_limit"),
    ("range-Kp-inf", sub("Kp = 2.0", "Kp = inf"), "channel[1].Kp"),
    ("range-expected_plant_gain-nan", sub("expected_plant_gain = 1.0", "expected_plant_gain = nan"), "channel[1].expected_plant_gain"),
    ("range-u_max-below-u_min", sub('name = "u1"', 'name = "u1"\nu_min = 1.0\nu_max = -1.0'), "input[1].u_max"),
    ("range-rate_max-zero", sub('name = "u1"', 'name = "u1"\nrate_max = 0.0'), "input[1].rate_max"),
    ("range-u0-outside", sub('name = "u2"', 'name = "u2"\nu_min = 0.0\nu_max = 1.0\nu0 = 2.0'), "input[2].u0"),
    ("range-u_min-nan", sub('name = "u1"', 'name = "u1"\nu_min = nan'), "input[1].u_min"),
    ("range-bad_sample_limit-zero", sub('reference = "generator"', 'reference = "generator"\nbad_sample_limit = 0'), "bad_sample_limit"),
    ("range-margin_warning-inf", sub('reference = "generator"', 'reference = "generator"\nmargin_warning = inf'), "margin_warning"),
    ("range-tune_margin-below-1", sub('reference = "generator"', 'reference = "generator"\ntune_margin = 0.5'), "tune_margin"),
    ("range-tune_margin-inf", sub('reference = "generator"', 'reference = "generator"\ntune_margin = inf'), "tune_margin"),
    ("range-name-identifier", sub('name = "linear2x2_ipid"', 'name = "linear-2x2"'), "name"),
    ("range-too-many-channels", channels(17), "channel"),
    # enums
    ("enum-f_form", sub('f_form = "derivative"', 'f_form = "magic"'), "f_form"),
    ("enum-reference", sub('reference = "generator"', 'reference = "psychic"'), "reference"),
    ("enum-mode", sub('reference = "generator"', 'reference = "generator"\nmode = "auto"'), "mode"),
    ("enum-anti_windup", sub('reference = "generator"', 'reference = "generator"\nanti_windup = "clamp"'), "anti_windup"),
    # inconsistent dimensions
    ("dims-alpha-rows", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = [[10.0, 0.0]]"), "alpha"),
    ("dims-alpha-row-length", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = [[10.0, 0.0, 1.0], [0.0, 10.0]]"), "alpha[1]"),
    ("dims-channels-vs-inputs", three_channels_two_inputs, "input"),
    ("dims-alpha-nan", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = [[nan, 0.0], [0.0, 10.0]]"), "alpha[1,1]"),
    # singular / ill-conditioned alpha
    ("singular-alpha", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = [[1.0, 2.0], [2.0, 4.0]]"), "alpha"),
    ("singular-alpha-zero", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = [[0.0, 0.0], [0.0, 0.0]]"), "alpha"),
    ("ill-conditioned-alpha", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = [[1.0, 1.0], [1.0, 1.0000000001]]"), "alpha"),
    # unknown keys
    ("unknown-top", sub("sample_period = 0.01", "sample_period = 0.01\nsample_perod = 0.01"), "sample_perod"),
    ("unknown-channel", sub("Kp = 2.0", "Kp = 2.0\nKq = 1.0"), "channel[1].Kq"),
    ("unknown-estimator", sub("window = 0.08", "window = 0.08\nwindw = 0.1"), "channel[2].estimator.windw"),
    ("unknown-input", sub('name = "u2"', 'name = "u2"\numax = 1.0'), "input[2].umax"),
    ("unknown-table", lambda t: t + "\n[extras]\nx = 1\n", "extras"),
    # TOML itself
    ("duplicate-key", sub("Kp = 2.0", "Kp = 2.0\nKp = 3.0"), "channel[1].Kp"),
    ("syntax-unclosed-array", sub("alpha = [[10.0, 0.0], [0.0, 10.0]]", "alpha = [[10.0, 0.0], [0.0, 10.0]"), "alpha"),
    ("syntax-missing-value", sub("sample_period = 0.01", "sample_period ="), "sample_period"),
]

IDS = [c[0] for c in CASES]


def bad_text(edit) -> str:
    text = edit(BASE)
    assert text != BASE
    return text


def check_line(msg: str, key: str):
    """One line, naming the key as `KEY`."""
    assert msg, "no error message"
    assert "\n" not in msg.strip(), f"more than one line:\n{msg}"
    assert f"`{key}`" in msg, f"the error does not name `{key}`: {msg}"


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_modelfree_check(case, tmp_path):
    _, edit, key = case
    cfg = tmp_path / "bad.toml"
    cfg.write_text(bad_text(edit))
    res = subprocess.run([str(cli()), "check", str(cfg)], capture_output=True, text=True)
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    assert res.stdout == "", res.stdout
    err = res.stderr.strip()
    assert err.startswith("error: "), err
    check_line(err, key)


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_modelfree_package(case, tmp_path):
    _, edit, key = case
    cfg = tmp_path / "bad.toml"
    cfg.write_text(bad_text(edit))
    out = tmp_path / "bad.fmu"
    res = subprocess.run([str(cli()), "package", str(cfg), "-o", str(out)], capture_output=True, text=True)
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    assert not out.exists(), "an FMU was written for an invalid configuration"
    err = res.stderr.strip()
    assert err.startswith("error: "), err
    check_line(err, key)


@pytest.fixture(scope="module")
def unpacked(tmp_path_factory):
    """The linear2x2 controller FMU unpacked once: (dir, GUID, library)."""
    fmu = controller_fmu("linear2x2")
    d = tmp_path_factory.mktemp("cfgerr") / "fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(d)
    (so,) = (d / "binaries" / "linux64").glob("*.so")
    return d, model_description(fmu).get("guid"), ctypes.CDLL(str(so))


@pytest.mark.parametrize("case", CASES, ids=IDS)
def test_fmi2_instantiate_with_edited_config(case, unpacked, tmp_path):
    _, edit, key = case
    src, guid, lib = unpacked
    d = tmp_path / "edited"
    shutil.copytree(src / "resources", d / "resources")
    (d / "resources" / "config.toml").write_text(bad_text(edit))
    host = Host(lib, guid, (d / "resources").as_uri())
    c = host.instantiate(logging_on=True)
    assert not c, "fmi2Instantiate accepted an invalid configuration"
    errors = host.errors()
    assert errors, f"no error logged: {host.records}"
    assert not any("GUID" in r.message for r in errors), [r.message for r in errors]
    msgs = [r.message for r in errors if f"`{key}`" in r.message]
    assert msgs, f"no logged error names `{key}`: {[r.message for r in errors]}"
    check_line(msgs[0], key)
    assert msgs[0].startswith("fmi2Instantiate: "), msgs[0]
