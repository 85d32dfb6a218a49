"""Test-wide settings."""

import os

import matplotlib
import torch

# pytest-xdist runs one worker per core: one torch thread each, or the workers' OpenMP threads oversubscribe the
# cores and spin (tens of times slower). Subprocesses (the Zoo tests) inherit the variable.
os.environ["OMP_NUM_THREADS"] = "1"
torch.set_num_threads(1)
matplotlib.use("Agg")
