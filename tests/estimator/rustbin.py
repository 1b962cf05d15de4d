"""Build and locate the Rust example binaries the estimator tests drive."""
import functools
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]


@functools.lru_cache(maxsize=None)
def cargo_example(name: str, package: str = "modelfree-core") -> str:
    subprocess.run(["cargo", "build", "--release", "-q", "-p", package, "--example", name], cwd=ROOT, check=True)
    return str(ROOT / "target" / "release" / "examples" / name)
