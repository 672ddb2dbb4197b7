"""`benchmark_command`: the `dreampcd benchmark` command's work, callable from Python."""

from __future__ import annotations

import os
from pathlib import Path

from dreampcd.errors import ConfigError
from dreampcd.evaluation.benchmark import BenchmarkReport, BenchmarkSettings, run_benchmark
from dreampcd.evaluation.methods import METHODS


def parse_groups(items: list[str]) -> dict[str, str]:
    """``["NAME=GROUP", ...]`` -> ``{NAME: GROUP}``."""
    groups = {}
    for item in items:
        name, sep, group = item.partition("=")
        if not sep or not name or not group:
            raise ConfigError(f"--group {item!r}: expected SEQUENCE_NAME=GROUP")
        groups[name] = group
    return groups


def parse_methods(text: str | None) -> tuple[str, ...]:
    """A comma-separated method list (None: all), validated against `METHODS`."""
    if not text:
        return tuple(METHODS)
    chosen = tuple(m.strip() for m in text.split(",") if m.strip())
    bad = [m for m in chosen if m not in METHODS]
    if bad:
        raise ConfigError(f"unknown method(s) {bad}; choose from {', '.join(METHODS)}")
    return tuple(m for m in METHODS if m in chosen)


def benchmark_command(train: list[Path], test: list[Path], out: str | os.PathLike,
                      quick: bool = False, weights: Path | None = None,
                      groups: list[str] | None = None, methods: str | None = None,
                      simulate: Path | None = None, seed: int = 0, progress: bool = True,
                      log=print, reuse: Path | None = None) -> BenchmarkReport:
    """Resolve the command's options and run `run_benchmark`. With ``simulate`` and no
    ``train``/``test``, the benchmark sets of `make_benchmark_sequences` are simulated (or
    reused) in that folder first."""
    if simulate is not None and not (train or test):
        from dreampcd.evaluation.sequences import make_benchmark_sequences

        sets = make_benchmark_sequences(simulate, quick=quick, workers=2, progress=progress)
        train, test = sets["train"], sets["test"]
    if not train or not test:
        raise ConfigError("give training (--train) and test (--test) sequences, or --simulate "
                          "DIR to simulate the benchmark sets")
    if weights is not None and not Path(weights).is_file():
        raise ConfigError(f"{weights}: --weights file not found")
    settings = BenchmarkSettings.default(quick, weights, seed)
    settings.methods = parse_methods(methods)
    return run_benchmark(train, test, out, settings, parse_groups(groups or []), progress, log,
                         reuse=reuse)
