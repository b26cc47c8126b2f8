"""``damperlab app [STUDY.toml]``: start the Streamlit workbench on this machine.

Safe defaults: the server binds to 127.0.0.1 (``--address`` to share it), runs headless,
sends no usage statistics, shows no tracebacks in the browser and refuses uploads above
5 MB. The paper's study opens by default (``studies/piston_intake_valve.toml`` in the
current folder, else the copy packaged with damperlab).
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import sys
from pathlib import Path

from engine.errors import InputError

HELP = "start the workbench (Streamlit) in the browser, on 127.0.0.1 by default"

#: upload limit of the server [MB] (the app also checks each upload's size)
MAX_UPLOAD_MB = 5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``damperlab app``."""
    parser.add_argument("study", nargs="?", help="study file to open (default: the paper's study)")
    parser.add_argument("--port", type=int, default=8501, help="port (default 8501)")
    parser.add_argument(
        "--address",
        default="127.0.0.1",
        help="address to bind (default 127.0.0.1: this machine only; 0.0.0.0 shares it)",
    )
    parser.add_argument(
        "--studies",
        metavar="DIR",
        default="studies",
        help="folder of the study files the app opens and saves (default ./studies)",
    )
    parser.add_argument(
        "--print-command", action="store_true", help="print the streamlit command and exit"
    )


def default_study() -> Path | None:
    """``./studies/piston_intake_valve.toml``, else the packaged copy, else None."""
    local = Path.cwd() / "studies" / "piston_intake_valve.toml"
    if local.is_file():
        return local
    try:
        from engine.study.spec import default_study_path

        path = default_study_path()
    except ImportError:
        return None
    return path if path.is_file() else None


#: Streamlit options of every server of the workbench (``damperlab app``; the browser
#: tests and the interaction benchmark start theirs with the same)
SERVER_OPTIONS: dict[str, str] = {
    "server.headless": "true",
    "server.maxUploadSize": str(MAX_UPLOAD_MB),
    "browser.gatherUsageStats": "false",
    "client.showErrorDetails": "none",
    "client.toolbarMode": "minimal",
    "theme.base": "light",
    # Streamlit runs a full garbage collection (gc.collect(2)) after every script run:
    # with numba, plotly, pandas and statsmodels loaded it took 0.15-0.2 s of CPU per
    # interaction, more than the page's script, beside the browser drawing the page
    # (tests/benchmarks/app_interactions.py). Python's own collector still runs.
    "runner.postScriptGC": "false",
}


def main_script() -> Path:
    """The app's entry script (``app/main.py`` of the installed package)."""
    from importlib.resources import files

    return Path(str(files("app").joinpath("main.py")))


def server_flags() -> list[str]:
    """The ``--option value`` pairs of :data:`SERVER_OPTIONS`, for ``streamlit run``."""
    return [part for key, value in SERVER_OPTIONS.items() for part in (f"--{key}", value)]


def build_command(args: argparse.Namespace) -> tuple[list[str], dict[str, str]]:
    """The ``streamlit run`` command line and its environment for ``args``."""
    if not 1 <= args.port <= 65535:
        raise InputError(f"--port {args.port}: expected 1 to 65535")
    try:
        ipaddress.ip_address(args.address)
    except ValueError:
        if args.address != "localhost":
            raise InputError(
                f"--address {args.address!r}: expected an IP address such as 127.0.0.1"
            ) from None
    study = Path(args.study) if args.study else default_study()
    if study is not None and not study.is_file():
        raise InputError(f"study file not found: {study}")
    if study is not None and study.suffix.lower() != ".toml":
        raise InputError(f"study file {study}: expected a .toml study file")
    script = main_script()
    cmd = [
        sys.executable,
        "-m",
        "streamlit",
        "run",
        str(script),
        "--server.address",
        args.address,
        "--server.port",
        str(args.port),
        *server_flags(),
    ]
    if study is not None:
        cmd += ["--", str(study.resolve())]
    env = dict(os.environ)
    env["DAMPERLAB_STUDIES"] = str(Path(args.studies).resolve())
    return cmd, env


def run(args: argparse.Namespace) -> int:
    """Start the server and wait for it (Ctrl-C stops it)."""
    import subprocess

    cmd, env = build_command(args)
    if args.print_command:
        print(" ".join(cmd))
        return 0
    loopback = args.address in ("localhost",) or ipaddress.ip_address(args.address).is_loopback
    host = "localhost" if loopback else args.address
    print(f"damperlab workbench: http://{host}:{args.port}  (Ctrl-C to stop)")
    if not loopback:
        print(
            f"note: bound to {args.address}: anyone who can reach this machine can use the "
            "workbench",
            file=sys.stderr,
        )
    import signal

    proc = subprocess.Popen(cmd, env=env)

    def forward(signum: int, _frame: object) -> None:  # stop the server with this command
        proc.send_signal(signum)

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, forward)
    try:
        return proc.wait()
    except KeyboardInterrupt:  # Ctrl-C reaches the server too (same process group)
        try:
            return proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            return proc.wait()
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=10)
