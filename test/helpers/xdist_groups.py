"""xdist groups shared by tests in more than one module (`pytest -n 2 --dist loadgroup`)."""

import pytest

COMPILED_BATCH = pytest.mark.xdist_group("compiled_batch")
"""On every test that runs the batch simulator's compiled loop (a SAMPLED batch of two or
more on a tabulated path): numba compiles its kernels once per process (cache=False, ~5
CPU-s), so these tests share one xdist worker."""
