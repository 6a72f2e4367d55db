"""Helpers of the study tests: tiny specs and the study command as a subprocess."""

import os
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[2]

TINY = """
name: tiny
duration: 1.0
seeds: [1, 2]
methods:
  none: {compensator.mode: 'off'}
  network: {}
conditions:
  - name: base
  - name: stiffness
    sweep: {wall_stiffness: [2000.0, 50000.0]}
  - name: noisy
    product: {noise_std: [0.0, 0.5], latency: [0, 1]}
"""
"""A study of 2 methods on 7 points x 2 seeds of 1 s: 56 runs, fast."""


def write_spec(directory, text, name='spec.yaml'):
    """Write a spec file and return its path."""
    path = Path(directory) / name
    path.write_text(text, encoding='utf-8')
    return path


def study(args, timeout=240, **kwargs):
    """Run ``python -m nnref.study.cli ARGS`` in the repository root; return CompletedProcess."""
    return subprocess.run([sys.executable, '-m', 'nnref.study.cli', *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL, env=dict(os.environ), **kwargs)


def outputs(directory):
    """Return (runs.csv bytes, summary.md bytes) of a study's output directory."""
    directory = Path(directory)
    return (directory / 'runs.csv').read_bytes(), (directory / 'summary.md').read_bytes()
