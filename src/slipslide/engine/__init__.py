"""The compiled engine: every numba function of the per-axle, per-sample loop.

One package, so that one cache key covers it all (:mod:`._cache`: the key hashes every
``*.py`` file here, whatever its name, so an edit to any kernel starts a fresh cache).

* :mod:`.layout`: the named state, parameters and event records (numpy structured dtypes);
* :mod:`.observer`: the observer step of ALGORITHM.md §3 and the Riccati gain recursion;
* :mod:`.detector`: the rolling deviation (§4 step 2) and opening an interval (step 3);
* :mod:`.compensator`: closing (step 4), accepting (step 5 with its guards) and
  compensating (step 6) an interval;
* :mod:`.loop`: the per-axle loop, which reads as the listing of §4;
* :mod:`.fusion`: the fused train odometry over every axle (ALGORITHM.md §8, the exact
  steps in ``docs/fusion.md``): its causal filter and the batch smoother's assembly
  (whole, or continued over a big log's chunks).

Compiled code elsewhere: the counters' one-pass unwrap (:mod:`slipslide.counter`, input
preparation below the engine's layer, not a step of the loop) and the simulators' own
physics (:mod:`slipslide.sim`, :mod:`slipslide.railsim`, kept apart from the estimators).

Python code elsewhere (``slipslide.pipeline``, ``slipslide.odometer``) fills the records
and calls the loop; nothing here imports the simulator.
"""

from slipslide.engine import _cache

_cache.install()
