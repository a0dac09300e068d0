"""The server and the benches run one thread per BLAS and OpenMP pool."""

import json
import subprocess
import sys


def test_one_thread_reaches_every_pool_even_when_nothing_is_loaded_yet():
    # A fresh interpreter, as `prefpolicy serve` and `python -m prefpolicy.bench.api`
    # start: numpy's and scipy's OpenBLAS and scikit-learn's OpenMP load only later.
    code = ("import json\nfrom threadpoolctl import threadpool_info\n"
            "from prefpolicy.server.threads import one_thread\n"
            "with one_thread():\n"
            "    import prefpolicy.service  # everything a request uses\n"
            "    print(json.dumps([[i['internal_api'], i['num_threads']]"
            " for i in threadpool_info()]))\n")
    pools = json.loads(subprocess.run([sys.executable, "-c", code], check=True,
                                      capture_output=True, text=True).stdout)
    assert {api for api, _ in pools} >= {"openblas", "openmp"}
    assert len([api for api, _ in pools if api == "openblas"]) == 2  # numpy's and scipy's
    assert all(threads == 1 for _, threads in pools)
