"""`python -m modelfree ARGS...`: runs the `modelfree` executable this wheel installed, with ARGS."""

import os
import subprocess
import sys
import sysconfig


def executable() -> str:
    """The installed executable: the wheel puts it in the environment's scripts directory."""
    name = "modelfree.exe" if os.name == "nt" else "modelfree"
    # The interpreter's own scheme, then the user scheme (`pip install --user`).
    dirs = [sysconfig.get_path("scripts")]
    user = f"{os.name}_user" if os.name == "nt" else "posix_user"
    if user in sysconfig.get_scheme_names():
        dirs.append(sysconfig.get_path("scripts", user))
    for d in dirs:
        path = os.path.join(d, name)
        if os.path.isfile(path):
            return path
    sys.exit(f"modelfree: the executable {name} is not in {sysconfig.get_path('scripts')}: reinstall the wheel")


def main() -> int:
    exe = executable()
    if os.name == "nt":
        # Windows has no exec: run it and pass its exit status on.
        return subprocess.call([exe, *sys.argv[1:]])
    os.execv(exe, [exe, *sys.argv[1:]])
    return 127  # not reached: execv replaced this process


if __name__ == "__main__":
    sys.exit(main())
