# Copyright 2026 The eha_control authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.


"""Many closed-loop runs at once: a process pool that keeps the input order."""

from concurrent.futures import as_completed, ProcessPoolExecutor
import math
import os
from typing import Callable, List, Optional, Sequence


def default_jobs() -> int:
    """Worker processes: the available cores, at most 2 (a shared machine)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:       # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(2, cores))


def run_parallel(func: Callable, items: Sequence, jobs: int,
                 progress: Optional[Callable[[int], None]] = None,
                 mp_context=None, initializer: Optional[Callable[[], None]] = None) -> List:
    """
    Apply ``func`` to ``items`` in ``jobs`` processes; results in input order.

    ``mp_context`` and ``initializer`` go to the ProcessPoolExecutor.
    """
    results: List = [None] * len(items)
    if progress:
        progress(0)
    if jobs <= 1:
        for i, item in enumerate(items):
            results[i] = func(item)
            if progress:
                progress(i + 1)
        return results
    with ProcessPoolExecutor(max_workers=jobs, mp_context=mp_context,
                             initializer=initializer) as pool:
        futures = {pool.submit(func, item): i for i, item in enumerate(items)}
        for done, fut in enumerate(as_completed(futures), 1):
            results[futures[fut]] = fut.result()
            if progress:
                progress(done)
    return results


def jsonable(x):
    """Return ``x`` with non-finite floats as None, for the studies' JSON files."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    return x
