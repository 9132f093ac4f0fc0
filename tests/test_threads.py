"""Thread limits: a frame's work on one thread, a process that shares the cores limited for
good (libraries it loads later included)."""
import json
import subprocess
import sys

import numba
import threadpoolctl

from irbf_core.threads import single_threaded

PROBE = """
import json, sys
import numpy  # BLAS loaded before the limit
from irbf_core.threads import limit_process_threads
limit_process_threads(1)
import numba, threadpoolctl
import scipy.linalg, scipy.sparse.linalg  # and the pools loaded after it
numpy.linalg.cholesky(numpy.eye(300) * 2.0)
# A kernel compiled after the limit (one the on-disk cache does not hold): numba reads its
# configuration again at every compilation.
twice = numba.njit(lambda x: 2.0 * x)
assert twice(1.5) == 3.0
print(json.dumps({"numba": numba.get_num_threads(),
                  "pools": [p["num_threads"] for p in threadpoolctl.threadpool_info()]}))
"""


def test_a_limited_process_runs_every_pool_on_its_share_even_those_loaded_later_and_compiles():
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    seen = json.loads(out.stdout.strip().splitlines()[-1])
    assert seen["numba"] == 1
    assert seen["pools"] and all(n == 1 for n in seen["pools"]), seen


def test_single_threaded_limits_a_block_and_gives_the_threads_back():
    before = numba.get_num_threads()
    blas_before = [p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"]
    with single_threaded():
        assert numba.get_num_threads() == 1
        assert all(p["num_threads"] == 1 for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas")
        with single_threaded():  # nested: still limited, and the outer block restores
            assert numba.get_num_threads() == 1
        assert numba.get_num_threads() == 1
    assert numba.get_num_threads() == before
    assert [p["num_threads"] for p in threadpoolctl.threadpool_info() if p["user_api"] == "blas"] == blas_before
