"""Host worker pools (cmsweep.processes): a kept pool serves the next use with the same processes,
and one whose process died is started afresh; a pool that is not kept is new each time."""

import concurrent.futures
import os

import pytest

from cmsweep import processes


def _pid(_):
    return os.getpid()


def _die(_):
    os._exit(1)


def _pids(**kw):
    with processes.pool(2, **kw) as executor:
        return set(executor.map(_pid, range(8)))


def test_a_kept_pool_serves_the_next_use_and_a_broken_one_is_replaced():
    first = _pids(keep=True)
    assert _pids(keep=True) <= first                   # the same processes, not new ones
    with pytest.raises(concurrent.futures.process.BrokenProcessPool):
        with processes.pool(2, keep=True) as executor:
            executor.submit(_die, 0).result()
    again = _pids(keep=True)                           # a working pool of new processes
    assert again and not again & first
    assert _pids(keep=True) <= again


def test_a_pool_not_kept_is_new_each_time():
    assert not _pids() & _pids()
