"""Test-wide settings."""

import os
import tempfile

import matplotlib
import torch

# pytest-xdist runs one worker per core: one torch thread each, or the workers' OpenMP threads oversubscribe the
# cores and spin (tens of times slower). Subprocesses (the Zoo tests) inherit the variable.
os.environ["OMP_NUM_THREADS"] = "1"
torch.set_num_threads(1)
# The key that signs the package's own model files (sb3_ecpp.trust): one for the test run, not the user's
os.environ.setdefault("SB3_ECPP_SIGNING_KEY", os.path.join(tempfile.mkdtemp(prefix="sb3-ecpp-tests-"), "signing.key"))
matplotlib.use("Agg")
