"""The `modelfree` wheels of scripts/dist (README, "Install").

- each wheel holds its platform's executable, the `python -m modelfree` package, both licences
  and the third-party notices, and its version is the crate's;
- `auditwheel show` accepts each Linux wheel with the tag it declares;
- the Linux wheel, pip-installed into a fresh venv, and the other two executables (win64 under
  wine, aarch64 under qemu-aarch64) write byte for byte what the source-built `modelfree` writes:
  the packaged FMU, `check`'s report and `simulate`'s CSV, on the shipped examples and on
  variants (coupled alpha, integral F, a tune experiment) whose u must be bit-identical.

The wheels are read from dist/ (``MODELFREE_DIST``); scripts/test builds them first. With
``MODELFREE_REQUIRE_WHEELS=all`` (scripts/test, with the cross toolchains) a missing wheel or
emulator fails instead of skipping; with ``linux64`` (without them), a missing Linux wheel does. The wine
and qemu runs take minutes: they run once per change of what they test (the wheel, the plant
FMUs, the cases and this file), and a run that passed leaves a stamp in the cache.
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from modelfree_build import cli  # noqa: E402

DIST = Path(os.environ.get("MODELFREE_DIST", ROOT / "dist"))
REQUIRE = os.environ.get("MODELFREE_REQUIRE_WHEELS", "")
CACHE = Path(os.environ.get("MODELFREE_CACHE") or Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "modelfree")
VERSION = re.search(r'^version = "(.+)"$', (ROOT / "Cargo.toml").read_text(), re.M).group(1)
TAGS = {"linux64": "manylinux_2_34_x86_64", "win64": "win_amd64", "aarch64-linux": "manylinux_2_34_aarch64"}
# The C stand-in for the DLL wine 8 lacks (Rust's standard library on Windows loads it).
BCRYPT = ROOT / "cli" / "tests" / "host" / "bcryptprimitives.c"


def absent(why: str, platform: str = "all"):
    """Skip, or fail where scripts/test requires `platform`."""
    if REQUIRE == "all" or (REQUIRE and REQUIRE == platform):
        pytest.fail(why)
    pytest.skip(why)


def wheel(platform: str) -> Path:
    path = DIST / f"modelfree-{VERSION}-py3-none-{TAGS[platform]}.whl"
    if not path.is_file():
        absent(f"{path} not built (scripts/dist)", platform)
    return path


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def run(cmd: list, **kw) -> subprocess.CompletedProcess:
    res = subprocess.run([str(c) for c in cmd], capture_output=True, **kw)
    assert res.returncode == 0, f"{cmd} failed ({res.returncode}):\n{res.stderr[-3000:]!r}"
    return res


# --- the wheels' contents --------------------------------------------------------------------


@pytest.mark.parametrize("platform", list(TAGS))
def test_each_wheel_holds_its_executable_the_module_and_the_licences(platform):
    w = wheel(platform)
    with zipfile.ZipFile(w) as z:
        names = set(z.namelist())
        exe = f"modelfree-{VERSION}.data/scripts/modelfree" + (".exe" if platform == "win64" else "")
        assert exe in names, sorted(names)
        assert {"modelfree/__init__.py", "modelfree/__main__.py"} <= names
        info = f"modelfree-{VERSION}.dist-info"
        meta = z.read(f"{info}/METADATA").decode()
        assert f"\nVersion: {VERSION}\n" in meta
        assert "\nLicense-Expression: MIT OR Apache-2.0\n" in meta
        for lic in ("LICENSE-MIT", "LICENSE-APACHE", "THIRD-PARTY-NOTICES.md"):
            assert z.read(f"{info}/licenses/{lic}") == (ROOT / lic).read_bytes(), lic
        assert f"\nTag: py3-none-{TAGS[platform]}\n" in z.read(f"{info}/WHEEL").decode()
        magic = z.read(exe)[:4]
    assert magic == (b"MZ\x90\x00" if platform == "win64" else b"\x7fELF"), magic


@pytest.mark.parametrize("platform", ["linux64", "aarch64-linux"])
def test_auditwheel_accepts_the_linux_wheels_with_their_declared_tag(platform):
    w = wheel(platform)
    out = run([ROOT / ".venv" / "bin" / "auditwheel", "show", w], text=True).stdout
    flat = " ".join(out.split())
    assert f'is consistent with the following platform tag: "{TAGS[platform]}"' in flat, out


# --- the Linux wheel in a fresh venv ---------------------------------------------------------


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh venv with the Linux wheel installed from the file (no index); its bin/."""
    w = wheel("linux64")
    env_dir = tmp_path_factory.mktemp("wheel") / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    run([env_dir / "bin" / "python", "-m", "pip", "install", "-q", "--no-index", w], text=True)
    return env_dir / "bin"


def test_the_installed_command_and_python_m_print_the_crate_version(installed, tmp_path):
    for cmd in ([installed / "modelfree"], [installed / "python", "-m", "modelfree"]):
        short = run([*cmd, "-V"], cwd=tmp_path, text=True).stdout
        assert short.strip() == f"modelfree {VERSION}", (cmd, short)
        # --version also names the embedded FMU binaries: all three, for FMI 2.0 and FMI 3.0
        long = run([*cmd, "--version"], cwd=tmp_path, text=True).stdout.strip()
        three = "linux64, aarch64-linux, win64"
        assert long == f"modelfree {VERSION} (FMU binaries: FMI 2.0 {three}; FMI 3.0 {three})", (cmd, long)
    # the exit status goes through python -m
    res = subprocess.run([installed / "python", "-m", "modelfree", "check", tmp_path / "missing.toml"], capture_output=True)
    assert res.returncode != 0 and b"missing.toml" in res.stderr


# --- every platform writes the same bytes ----------------------------------------------------


def plant_fmus() -> Path:
    """Both plant FMUs with every platform's binary, in a fresh folder."""
    run(["cargo", "build", "--release", "-q", "-p", "modelfree-plants"], cwd=ROOT)
    cross = run([ROOT / "scripts" / "fmu-binaries-dir", "plant"], text=True).stdout.strip()
    out = ROOT / "target" / "tmp" / "dist-plants"
    shutil.rmtree(out, ignore_errors=True)
    args = ["--cross", cross] if Path(cross).is_dir() else []
    run([ROOT / "target" / "release" / "package-plant-fmus", "--out", out, *args])
    return out


def variant(src: str, dst: Path, **changes) -> None:
    """examples/<src> with top-level keys replaced (TOML values given as text), written to dst."""
    text = (ROOT / "examples" / src).read_text()
    for k, v in changes.items():
        text, n = re.subn(rf"^{k} = .*$", f"{k} = {v}", text, count=1, flags=re.M)
        assert n == 1, k
    dst.write_text(text)


def inputs(work: Path, plants: Path) -> None:
    """The cases' inputs, copied into `work`, so that every platform's run names them by the same
    relative paths (and prints the same text)."""
    work.mkdir(parents=True, exist_ok=True)
    for f in ("linear2x2.toml", "three_tanks.toml"):
        shutil.copy(ROOT / "examples" / f, work / f)
    for f in ("linear2x2.fmu", "three_tanks.fmu"):
        shutil.copy(plants / f, work / f)
    variant("linear2x2.toml", work / "coupled.toml", alpha="[[10.0, 2.0], [-1.5, 10.0]]")
    variant("linear2x2.toml", work / "integral.toml", f_form='"integral"')


def sim(cfg: str, plant: str, stop: str, out: str, *more: str) -> list[str]:
    return ["simulate", cfg, "--plant", plant, "--quiet", "--stop-time", stop, "--output-file", out, *more]


# name -> `modelfree` arguments (relative to the work folder); a case that writes a file names it
# <name>.out. The linear example has an n = 2 channel (y2) beside its n = 1 one.
CASES = {
    "package_linear": ["package", "linear2x2.toml", "-o", "package_linear.out"],
    "package_tanks": ["package", "three_tanks.toml", "-o", "package_tanks.out"],
    "check_linear": ["check", "linear2x2.toml"],
    "check_tanks": ["check", "three_tanks.toml"],
    # with measurement noise: the plants' draws must be the same bits everywhere too
    "simulate_linear": sim("linear2x2.toml", "linear2x2.fmu", "10", "simulate_linear.out", "--start-value", "plant.noise_std", "0.01"),
    "simulate_tanks": sim("three_tanks.toml", "three_tanks.fmu", "600", "simulate_tanks.out", "--start-value", "plant.noise_std", "0.0005"),
    "simulate_coupled": sim("coupled.toml", "linear2x2.fmu", "10", "simulate_coupled.out"),
    "simulate_integral": sim("integral.toml", "linear2x2.fmu", "10", "simulate_integral.out"),
    "simulate_tune": sim("linear2x2.toml", "linear2x2.fmu", "40", "simulate_tune.out", "--start-value", "controller.mode", "3",
                         "--start-value", "plant.noise_std", "0.01", "--start-value", "controller.tune_amplitude[1]", "6",
                         "--start-value", "controller.tune_amplitude[2]", "6"),
}


def run_all(prefix: list, work: Path, plants: Path, env=None) -> dict[str, bytes]:
    """Runs every case with `prefix` (the executable, or its emulator and it); what each wrote:
    its file, else its standard output (Windows' line ends undone)."""
    inputs(work, plants)
    got = {}
    for name, args in CASES.items():
        res = run([*prefix, *args], cwd=work, env=env)
        f = work / f"{name}.out"
        got[name] = f.read_bytes() if f.exists() else res.stdout.replace(b"\r\n", b"\n")
    return got


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """What the source-built `modelfree` (target/release) writes, and the plants it ran."""
    plants = plant_fmus()
    work = tmp_path_factory.mktemp("reference")
    return run_all([cli()], work, plants), plants


def tune_status(csv: bytes) -> float:
    """The last tune_status of a simulate CSV."""
    rows = csv.decode().splitlines()
    col = rows[0].split(",").index("controller.tune_status")
    return float(rows[-1].split(",")[col])


def compare(platform: str, got: dict[str, bytes], want: dict[str, bytes]):
    for name in want:
        assert got[name] == want[name], f"{platform}: {name} differs from the source-built modelfree's"
        # a real run: the FMU is a zip, the CSVs have rows of finite numbers
        if name.startswith("package"):
            assert got[name][:2] == b"PK"
        if name.startswith("simulate"):
            rows = got[name].decode().splitlines()
            assert len(rows) > 100 and all("inf" not in r and "NaN" not in r for r in rows), name
    # the experiment ran to a proposal (2: ready), so the whole identification and its check ran
    assert tune_status(got["simulate_tune"]) == 2.0
    print(f"{platform}: {len(want)} outputs equal the source-built modelfree's byte for byte")


def stamp(platform: str, exe: bytes, plants: Path) -> Path:
    """The stamp of a passed run of `platform`'s executable on these exact inputs."""
    h = hashlib.sha256(exe)
    for f in sorted(plants.glob("*.fmu")) + sorted((ROOT / "examples").glob("*.toml")) + [Path(__file__), BCRYPT]:
        h.update(f.read_bytes())
    return CACHE / "checks" / f"wheel-{platform}-{h.hexdigest()[:20]}"


def test_the_linux_wheel_writes_what_the_source_built_cli_writes(installed, reference, tmp_path):
    want, plants = reference
    compare("linux64 (wheel)", run_all([installed / "modelfree"], tmp_path, plants), want)


def extracted_exe(platform: str, dest: Path) -> Path:
    with zipfile.ZipFile(wheel(platform)) as z:
        member = next(n for n in z.namelist() if "/scripts/modelfree" in n)
        out = dest / Path(member).name
        out.write_bytes(z.read(member))
    out.chmod(0o755)
    return out


def test_the_windows_executable_under_wine_writes_the_same_bytes(reference, tmp_path):
    want, plants = reference
    for tool in ("wine", "x86_64-w64-mingw32-gcc"):
        if shutil.which(tool) is None:
            absent(f"{tool} not installed (scripts/setup installs it)")
    exe = extracted_exe("win64", tmp_path)
    done = stamp("win64", exe.read_bytes(), plants)
    if done.exists():
        pytest.skip(f"passed before on these exact inputs ({done}); delete it to rerun")
    # Wine 8 has no bcryptprimitives.dll: the stand-in goes beside the executable.
    run(["x86_64-w64-mingw32-gcc", "-O2", "-shared", "-o", tmp_path / "bcryptprimitives.dll", BCRYPT, "-ladvapi32"])
    env = {**os.environ, "WINEPREFIX": str(ROOT / "target" / "tmp" / "wineprefix"), "WINEDEBUG": "-all"}
    got = run_all(["wine", exe], tmp_path / "work", plants, env=env)
    compare("win64 (wine)", got, want)
    done.parent.mkdir(parents=True, exist_ok=True)
    done.write_text("passed\n")


def test_the_aarch64_executable_under_qemu_writes_the_same_bytes(reference, tmp_path):
    want, plants = reference
    if shutil.which("qemu-aarch64") is None or not Path("/usr/aarch64-linux-gnu").is_dir():
        absent("qemu-aarch64 or the aarch64 sysroot not installed (scripts/setup installs them)")
    exe = extracted_exe("aarch64-linux", tmp_path)
    done = stamp("aarch64-linux", exe.read_bytes(), plants)
    if done.exists():
        pytest.skip(f"passed before on these exact inputs ({done}); delete it to rerun")
    got = run_all(["qemu-aarch64", "-L", "/usr/aarch64-linux-gnu", exe], tmp_path / "work", plants)
    compare("aarch64-linux (qemu)", got, want)
    done.parent.mkdir(parents=True, exist_ok=True)
    done.write_text("passed\n")
