"""Command line: ``python -m jaxnav.train config=configs/ppo.yaml [section.key=value ...]``.

Bad input prints one line and exits with code 2. See :mod:`jaxnav.runner` for the rest.
"""

from __future__ import annotations

import time
from pathlib import Path

from jaxnav.cli import run_main, split_args
from jaxnav.config import ConfigError, load_config

# where this command runs, not what the run is: a resumed run takes them from its own
# command line (a run trained on 4 devices or 2 hosts resumes on 1)
RUNTIME_KEYS = ("devices", "coordinator", "num_processes", "process_id")


def resolve_run(argv: list[str]):
    """(config, run_dir, resume) from the command line."""
    opts, overrides = split_args(argv, {"config": ""})
    cfg = load_config(opts["config"] or None, overrides)
    run_dir = cfg.train.run_dir
    if cfg.train.resume:
        if not run_dir:
            runs = sorted(Path("runs").glob(f"{cfg.algo}-*"))
            if not runs:
                raise ConfigError("train.resume", "no run to resume: set train.run_dir=DIR")
            run_dir = str(runs[-1])
        saved = Path(run_dir) / "config.yaml"
        if not saved.exists():
            raise ConfigError("train.run_dir", f"{run_dir} holds no config.yaml to resume from")
        # the run's own config, with this command's overrides on top (e.g. more steps)
        here = [f"train.{k}={getattr(cfg.train, k)}" for k in RUNTIME_KEYS]
        cfg = load_config(
            saved, [*here, *overrides, f"train.run_dir={run_dir}", "train.resume=true"]
        )
    else:
        if not run_dir:
            run_dir = f"runs/{cfg.algo}-{time.strftime('%Y%m%d-%H%M%S')}"
        elif (Path(run_dir) / "checkpoints").exists():
            raise ConfigError(
                "train.run_dir",
                f"{run_dir} already holds a run: add "
                "train.resume=true to continue it, or pick another directory",
            )
    return cfg, Path(run_dir), cfg.train.resume


def main(argv: list[str]) -> int:
    cfg, run_dir, resume = resolve_run(argv)
    from jaxnav.runner import run_training

    print(f"run directory: {run_dir}")
    return run_training(cfg, run_dir, resume)


if __name__ == "__main__":
    run_main(main)
